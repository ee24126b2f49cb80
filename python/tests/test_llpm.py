"""Tests of the llpm Python package against fixtures the Rust crates wrote
(``tests/python_package.rs`` makes them and runs ``python test_llpm.py FIXTURES.json``).

Plain Python: every ``test_*`` function runs, the last line is ``N passed, M failed``.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
import warnings
from typing import Any, Callable

import gymnasium as gym
import numpy as np

import llpm

FIX: dict[str, Any] = {}
NAME_TO_ID = {name: env_id for env_id, name in llpm.ENV_IDS.items()}


def _raises(exc: type[BaseException], fn: Callable[[], Any], *needles: str) -> None:
    try:
        fn()
    except exc as err:
        for n in needles:
            assert n in str(err), f"{n!r} not in {err!r}"
        return
    raise AssertionError(f"expected {exc.__name__}")


def test_check_env_passes_for_every_env_with_rendering() -> None:
    from gymnasium.utils.env_checker import check_env

    assert set(llpm.env_names()) == set(llpm.ENV_IDS.values())
    for env_id in llpm.ENV_IDS:
        env = gym.make(env_id, render_mode="rgb_array")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env.unwrapped)
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (400, 400, 3) and img.dtype == np.uint8, env_id
        assert (img != 255).any(), f"{env_id}: an empty picture"
        env.close()


def test_gym_env_replays_the_rust_trace_bit_for_bit() -> None:
    for tr in FIX["traces"]:
        env = gym.make(NAME_TO_ID[tr["env"]])
        u = env.unwrapped
        assert env.observation_space.shape == (tr["obs_dim"],)
        if tr["discrete_n"] is None:
            assert env.action_space.shape == (tr["action_dim"],)
        else:
            assert env.action_space.n == tr["discrete_n"]
        assert u.dt_s == tr["dt_s"] and u.llpm_spec["max_episode_steps"] == tr["max_episode_steps"]
        obs, info = env.reset(seed=tr["seed"])
        assert np.array_equal(obs, np.float32(tr["obs"][0])), tr["env"]
        for t, a in enumerate(tr["actions"]):
            action = int(a[0]) if tr["discrete_n"] is not None else np.float32(a)
            obs, r, term, trunc, info = env.step(action)
            where = f"{tr['env']} ({tr['policy']}) step {t}"
            assert np.array_equal(obs, np.float32(tr["obs"][t + 1])), where
            assert np.float32(r) == np.float32(tr["rewards"][t]), where
            assert (term, trunc) == (tr["terminated"][t], tr["truncated"][t]), where
        assert term or trunc, "the trace ends its episode"


def test_render_draws_the_pixels_of_the_rust_renderer() -> None:
    for tr in FIX["traces"]:
        fr = tr["frames"]
        shape = (fr["size"], fr["size"], 3)
        where = f"{tr['env']} ({tr['policy']})"
        env = gym.make(NAME_TO_ID[tr["env"]], render_mode="rgb_array")
        env.reset(seed=tr["seed"])
        for a in tr["actions"]:
            env.step(int(a[0]) if tr["discrete_n"] is not None else np.float32(a))
        img = env.render()
        assert img.shape == shape and img.dtype == np.uint8, where
        expected = np.fromfile(fr["replay"], dtype=np.uint8).reshape(shape)
        assert np.array_equal(img, expected), f"{where}: {(img != expected).any(axis=2).sum()} pixels differ after the replay"
        fresh = gym.make(NAME_TO_ID[tr["env"]], render_mode="rgb_array").unwrapped
        fresh.set_state(np.float64(fr["state"]))
        expected = np.fromfile(fr["state_frame"], dtype=np.uint8).reshape(shape)
        assert np.array_equal(fresh.render(), expected), f"{where}: the restored state's picture differs"
    _raises(ValueError, gym.make("llpm/Car-v0").unwrapped._rust.render, "render=True")


def test_terminated_and_truncated_carry_the_rust_meaning() -> None:
    by = {(t["env"], t["policy"]): t for t in FIX["traces"]}
    goal = by[("acrobot", "expert")]
    assert goal["terminated"][-1] and gym.make("llpm/Acrobot-v0").unwrapped.termination == "success"
    idle = by[("acrobot", "constant")]
    assert idle["truncated"][-1] and not idle["terminated"][-1] and len(idle["actions"]) == 500
    for name in ("car", "quadrotor", "hopper-standing", "walker-standing"):
        env = gym.make(NAME_TO_ID[name])
        assert env.unwrapped.termination == "failure", name
        assert by[(name, "uniform")]["terminated"][-1], f"{name}: random actions fail"


def test_seeding_is_reproducible_and_continues_the_stream() -> None:
    for env_id in llpm.ENV_IDS:
        a, b = gym.make(env_id), gym.make(env_id)
        o1, _ = a.reset(seed=42)
        o2, _ = b.reset(seed=42)
        assert np.array_equal(o1, o2), env_id
        o3, _ = a.reset(seed=43)
        assert not np.array_equal(o1, o3), f"{env_id}: another seed, another start"
        # reset() without a seed continues the stream, identically for both.
        b.reset(seed=43)
        n1, _ = a.reset()
        n2, _ = b.reset()
        assert np.array_equal(n1, n2) and not np.array_equal(n1, o3), env_id
        n3, _ = a.reset()
        assert not np.array_equal(n1, n3), f"{env_id}: reset() draws a new start"
        # A fresh env's reset() is reset(seed=0) (llpm's envs start from seed 0).
        f1, _ = gym.make(env_id).reset()
        f2, _ = gym.make(env_id).reset(seed=0)
        assert np.array_equal(f1, f2), env_id
    assert llpm.derive_seed(7, 1, 3) == FIX["derive_seed_7_1_3"]


def test_vector_env_gives_the_single_envs_trajectories_with_autoreset() -> None:
    n, seed, steps = 3, 7, 60
    for name in ("car", "acrobot", "hopper-standing"):
        venv = gym.make_vec(NAME_TO_ID[name], num_envs=n, vectorization_mode="vector_entry_point")
        assert isinstance(venv.unwrapped, llpm.LlpmVectorEnv)
        singles = [gym.make(NAME_TO_ID[name]) for _ in range(n)]
        obs, _ = venv.reset(seed=seed)
        for i, env in enumerate(singles):
            o, _ = env.reset(seed=llpm.derive_seed(seed, llpm._llpm.ENV_STREAM, i))
            assert np.array_equal(obs[i], o), f"{name} env {i} reset"
        rng = np.random.default_rng(0)
        ended = 0
        for t in range(steps):
            actions = venv.action_space.sample() if name == "acrobot" else rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
            obs, rew, term, trunc, infos = venv.step(actions)
            for i, env in enumerate(singles):
                o, r, te, tr, _ = env.step(actions[i])
                assert (te, tr) == (term[i], trunc[i]) and np.float32(r) == np.float32(rew[i]), f"{name} env {i} step {t}"
                if te or tr:
                    ended += 1
                    assert infos["_final_obs"][i] and np.array_equal(infos["final_obs"][i], o)
                    o, _ = env.reset()
                assert np.array_equal(obs[i], o), f"{name} env {i} step {t}"
        if name != "acrobot":
            assert ended > 0, f"{name}: random actions end some episodes within {steps} steps"
    _raises(ValueError, lambda: llpm.LlpmVectorEnv("car", 2, 0).step(np.zeros((2, 2))), "reset")
    v = llpm.LlpmVectorEnv("car", 2, 0)
    v.reset()
    _raises(ValueError, lambda: v.step(np.array([[0.0, np.nan], [0.0, 0.0]])), "env 0")


def test_proxy_reward_is_the_rust_proxys_reward() -> None:
    tr = next(t for t in FIX["traces"] if "proxy_rewards" in t)
    env = llpm.ProxyReward(gym.make("llpm/Car-v0"), FIX["proxy"])
    env.reset(seed=tr["seed"])
    for t, a in enumerate(tr["actions"]):
        _, r, term, _, info = env.step(np.float32(a))
        # The Rust side computed the whole trace as one batch, here one transition at a time:
        # faer may pick other kernels for other batch sizes, hence the float32 tolerance.
        assert np.isclose(r, tr["proxy_rewards"][t], rtol=2e-6, atol=2e-6), f"step {t}: {r} vs {tr['proxy_rewards'][t]}"
        assert np.float32(info["task_reward"]) == np.float32(tr["rewards"][t])
    assert term
    # The terminal value llpm bootstraps with, added once at termination: by default the
    # model's own reward of staying in the terminal state, as llpm's learner computes it.
    env = llpm.ProxyReward(gym.make("llpm/Car-v0"), FIX["proxy"], terminal_gamma=0.99)
    env.reset(seed=tr["seed"])
    for a in tr["actions"]:
        obs, r, term, _, info = env.step(np.float32(a))
    here = np.asarray(obs, np.float32)[None, :]
    stay = float(env.model.rewards(here, here)[0])
    assert np.isclose(info["terminal_value"], stay / (1 - 0.99), rtol=1e-5)
    assert np.isclose(r, tr["proxy_rewards"][-1] + 0.99 * info["terminal_value"], rtol=1e-5)
    # terminal="meaning": the model's least reward at a failure (the car leaving the track).
    env = llpm.ProxyReward(gym.make("llpm/Car-v0"), FIX["proxy"], terminal_gamma=0.99, terminal="meaning")
    env.reset(seed=tr["seed"])
    for a in tr["actions"]:
        _, r, term, _, info = env.step(np.float32(a))
    lo, _ = env.model.bounds
    assert np.isclose(info["terminal_value"], lo / (1 - 0.99), rtol=1e-5)
    assert not np.isclose(lo, stay), "the two treatments differ here"
    _raises(ValueError, lambda: llpm.ProxyReward(gym.make("llpm/Car-v0"), FIX["proxy"], terminal="goal"), "terminal")
    # The vector env computes the same rewards in Rust.
    venv = llpm.LlpmVectorEnv("car", 1, 0, proxy=FIX["proxy"])
    model = env.model
    obs, _ = venv.reset(seed=5)
    a = np.zeros((1, 2), np.float32)
    nxt, r, *_ = venv.step(a)
    assert np.float32(r[0]) == model.rewards(obs, nxt)[0]
    # A model of another env is refused, naming the file.
    _raises(ValueError, lambda: llpm.ProxyReward(gym.make("llpm/Quadrotor-v0"), FIX["proxy"]), "proxy.safetensors")
    _raises(OSError, lambda: llpm.ProxyReward(gym.make("llpm/Car-v0"), "/nonexistent/p.safetensors"), "p.safetensors")


def test_load_expert_reads_llpm_expert_datasets() -> None:
    d = FIX["expert_dir"]
    trajs = llpm.load_expert(d)
    with np.load(os.path.join(d, "observations.npz")) as z:
        obs, lengths = z["observations"], z["traj_lengths"]
    assert [len(t) for t in trajs] == list(lengths) and len(trajs) == 4
    assert np.array_equal(np.concatenate(trajs), obs) and trajs[0].dtype == np.float32
    csv = llpm.load_expert(FIX["expert_csv_dir"])
    assert len(csv) == 2 and all(t.shape[1] == 4 for t in csv)
    # Round trip through save_expert, both formats.
    out = os.path.join(FIX["work"], "resaved")
    llpm.save_expert(out, trajs)
    assert all(np.array_equal(a, b) for a, b in zip(llpm.load_expert(out), trajs))
    out_csv = os.path.join(FIX["work"], "resaved-csv")
    llpm.save_expert(out_csv, trajs, ["a", "b", "c", "d"], fmt="csv")
    assert all(np.allclose(a, b) for a, b in zip(llpm.load_expert(out_csv), trajs))
    _raises(OSError, lambda: llpm.load_expert("/nonexistent/observations.npz"), "/nonexistent/observations.npz")
    bad = os.path.join(FIX["work"], "bad.npz")
    np.savez(bad, observations=np.zeros((3, 2), np.float32))
    _raises(ValueError, lambda: llpm.load_expert(bad), "bad.npz", "traj_lengths")


def test_load_expert_reads_car_logs() -> None:
    from mcap.writer import Writer

    log = os.path.join(FIX["work"], "logs", "car-1.mcap")
    os.makedirs(os.path.dirname(log), exist_ok=True)
    names = ["speed_error", "heading_error", "lateral_error", "speed"]
    with open(log, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("llpm.car.State", "jsonschema", b"{}")
        ch = w.register_channel("/car/state", "json", schema)
        # cycles 0-2 driven, 3 stopped (ends drive 1), 4 stopped, 5-6 driven (drive 2, open).
        for c in range(7):
            stopped = "operator" if c in (3, 4) else None
            msg = {"cycle": c, "pose": [0.0, 0.0, 0.0, 0.3], "features": [0.1 * c, 0.0, 0.01, 0.3],
                   "obs_names": names, "stopped": stopped, "policy_version": 1}
            w.add_message(ch, log_time=c, publish_time=c, data=json.dumps(msg).encode())
        w.finish()
    drives = llpm.load_expert(os.path.dirname(log))
    assert [len(d) for d in drives] == [4, 2], [d.shape for d in drives]
    assert np.allclose(drives[0][:, 0], [0.0, 0.1, 0.2, 0.3]) and np.allclose(drives[1][:, 0], [0.5, 0.6])
    not_log = os.path.join(FIX["work"], "not-a-log.mcap")
    with open(not_log, "wb") as f:
        f.write(b"hello")
    _raises(ValueError, lambda: llpm.load_expert(not_log), "not-a-log.mcap")


def test_load_policy_acts_and_errors_name_the_file() -> None:
    car = llpm.load_policy(FIX["car_policy"])
    assert car.env == "car" and car.obs_dim == 4 and car.action_dim == 2 and car.discrete_n is None
    obs = llpm.load_expert(FIX["expert_dir"])[0]
    batch = car.act(obs)
    assert batch.shape == (len(obs), 2)
    assert np.allclose(car.act(obs[3]), batch[3], rtol=1e-6, atol=1e-6)
    # The numpy forward pass of the file's documented format gives the same actions.
    mean, inv_std, clip = car.normalizer()
    x = np.clip((obs - mean) * inv_std, -clip, clip)
    for w, b, act in car.layers():
        x = x @ w.T + b
        x = np.tanh(x) if act == "tanh" else np.maximum(x, 0) if act == "relu" else x
    assert np.allclose(x, batch, atol=1e-5), np.abs(x - batch).max()
    acro = llpm.load_policy(FIX["acrobot_policy"])
    a = acro.act(np.zeros(6, np.float32))
    assert isinstance(a, int) and 0 <= a < 3
    # It drives the gym env.
    env = gym.make("llpm/Car-v0")
    o, _ = env.reset(seed=0)
    o, *_ = env.step(car.act(o))
    _raises(OSError, lambda: llpm.load_policy("/nonexistent/policy.safetensors"), "/nonexistent/policy.safetensors")
    _raises(ValueError, lambda: llpm.load_policy(FIX["proxy"]), "proxy.safetensors", "llpm.kind")


def test_onnx_export_matches_llpms_forward_pass() -> None:
    import onnxruntime as ort

    rng = np.random.default_rng(1)
    for key, d in (("car_policy", 4), ("acrobot_policy", 6)):
        policy = llpm.load_policy(FIX[key])
        out = os.path.join(FIX["work"], f"{key}.onnx")
        llpm.export_onnx(FIX[key], out)
        sess = ort.InferenceSession(out, providers=["CPUExecutionProvider"])
        obs = (rng.normal(size=(64, d)) * 3).astype(np.float32)
        got = sess.run(["action"], {"obs": obs})[0]
        want = policy.act(obs)
        if policy.discrete_n is None:
            assert np.abs(got - want).max() < 1e-5, np.abs(got - want).max()
        else:
            assert np.array_equal(got, want), (got, want)
        meta = {p.key: p.value for p in __import__("onnx").load(out).metadata_props}
        assert meta["llpm.kind"] == "policy"


def test_imitation_and_minari_converters_write_llpm_datasets() -> None:
    rng = np.random.default_rng(2)
    trajs = [rng.normal(size=(n, 3)).astype(np.float32) for n in (5, 8, 3)]
    # imitation 0.3-0.4 npz: obs (all T_k + 1 rows back to back), acts, indices (split points).
    acts = [np.zeros((len(t) - 1, 1), np.float32) for t in trajs]
    indices = np.cumsum([len(a) for a in acts])[:-1]
    legacy = os.path.join(FIX["work"], "imitation.npz")
    np.savez_compressed(legacy, obs=np.concatenate(trajs), acts=np.concatenate(acts), indices=indices,
                        terminal=np.ones(3, bool), infos=np.zeros(sum(len(a) for a in acts)))
    out = llpm.from_imitation(legacy, os.path.join(FIX["work"], "from-imitation"))
    back = llpm.load_expert(os.path.dirname(out))
    assert all(np.array_equal(a, b) for a, b in zip(back, trajs)) and len(back) == 3

    class Traj:  # duck-typed imitation.data.types.Trajectory
        def __init__(self, obs: np.ndarray) -> None:
            self.obs = obs

    out = llpm.from_imitation([Traj(t) for t in trajs], os.path.join(FIX["work"], "from-objects"))
    assert all(np.array_equal(a, b) for a, b in zip(llpm.load_expert(out), trajs))
    # Minari's HDF5 layout: DIR/data/main_data.hdf5, a group per episode.
    import h5py

    root = os.path.join(FIX["work"], "minari", "llpm-test-v0")
    os.makedirs(os.path.join(root, "data"))
    with h5py.File(os.path.join(root, "data", "main_data.hdf5"), "w") as f:
        for k, t in enumerate(trajs + [trajs[0]] * 9):  # episode_10 sorts after episode_9
            g = f.create_group(f"episode_{k}")
            g.attrs["id"] = k
            g.create_dataset("observations", data=t.astype(np.float64))
            g.create_dataset("actions", data=np.zeros((len(t) - 1, 1)))
    out = llpm.from_minari(root, os.path.join(FIX["work"], "from-minari"))
    back = llpm.load_expert(out)
    assert len(back) == 12 and all(np.allclose(a, b) for a, b in zip(back, trajs))
    _raises(ValueError, lambda: llpm.from_minari(FIX["work"], os.path.join(FIX["work"], "x")), "main_data.hdf5")


def test_config_files_and_bad_names_are_checked() -> None:
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    hw = os.path.join(repo, "configs", "car-hardware.toml")
    env = gym.make("llpm/Car-v0", config=hw)
    assert env.unwrapped.dt_s == 0.5
    _raises(ValueError, lambda: gym.make("llpm/Acrobot-v0", config=hw), "car-hardware.toml", "acrobot")
    _raises(OSError, lambda: gym.make("llpm/Car-v0", config="/nonexistent/c.toml"), "/nonexistent/c.toml")
    bad = os.path.join(FIX["work"], "bad.toml")
    with open(bad, "w") as f:
        f.write('[env]\nname = "car"\n[env.car]\ndelay = 2\n')
    _raises(ValueError, lambda: gym.make("llpm/Car-v0", config=bad), "bad.toml", "delay")
    _raises(ValueError, lambda: llpm.LlpmEnv("cat"), "cat")
    car = gym.make("llpm/Car-v0")
    car.reset(seed=0)
    _raises(ValueError, lambda: car.step(np.zeros(3)), "action")


def main() -> int:
    with open(sys.argv[1], encoding="utf-8") as f:
        FIX.update(json.load(f))
    only = sys.argv[2:]
    tests = [(n, fn) for n, fn in globals().items() if n.startswith("test_") and callable(fn) and (not only or n in only)]
    passed = failed = 0
    for name, fn in tests:
        try:
            fn()
            passed += 1
            print(f"ok   {name}")
        except Exception:  # noqa: BLE001 - report every failure, then the count
            failed += 1
            print(f"FAIL {name}\n{traceback.format_exc()}")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
