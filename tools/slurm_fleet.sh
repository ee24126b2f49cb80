#!/usr/bin/env bash
# A training on a SLURM allocation: the router and the learner on the first node, one actor per
# task on the others, over mutual TLS. The run directory must be on a file system every node
# sees (the actors read RUN_DIR/run.key and RUN_DIR/weights.pub). Submit with e.g.
#   sbatch --nodes=5 --ntasks-per-node=8 tools/slurm_fleet.sh configs/hopper-fleet.toml runs/fleet
# where the config's [transport.zenoh] is: mode = "client", connect = ["tls/ROUTER:7447"],
# tls = { root_ca = "certs/ca.pem", certificate = "certs/learner.pem", key = "certs/learner.key" }
# with ROUTER the first node's name, and `llpm certs certs --san ROUTER --actors 100-355` run
# once beforehand (actor task N is actor 100 + N and holds certs/actor-(100 + N).pem/.key).
# Each process is given its own certificate and key only (--tls-ca/--tls-cert/--tls-key), and
# the script refuses a certs directory holding the CA key (`llpm certs` keeps it in certs-ca/).
# LLPM (the binary), LLPM_ROUTER_PORT (7447), LLPM_TLS_DIR (certs), LLPM_ACTOR_IDS (100-355,
# the ids the router and the learner admit) and LLPM_ACTOR_WAIT_S (60, how long an actor waits
# for a silent learner) change the defaults. tests/tls.rs runs this script on one machine with
# stand-ins for srun and scontrol.
#SBATCH --job-name=llpm-fleet
#SBATCH --time=02:00:00
set -euo pipefail
config=${1:?config file}
run_dir=${2:?run directory on a shared file system}
llpm=${LLPM:-llpm}
port=${LLPM_ROUTER_PORT:-7447}
tls_dir=${LLPM_TLS_DIR:-certs}
wait_s=${LLPM_ACTOR_WAIT_S:-60}
actor_ids=${LLPM_ACTOR_IDS:-100-355}
if [ -e "$tls_dir/ca.key" ]; then
  echo "$tls_dir/ca.key: the CA key must not be handed to the nodes; move it out (llpm certs keeps it in $tls_dir-ca/)" >&2
  exit 1
fi
tls_of() { echo "--tls-ca $tls_dir/ca.pem --tls-cert $tls_dir/$1.pem --tls-key $tls_dir/$1.key"; }
nodes=($(scontrol show hostnames "$SLURM_JOB_NODELIST"))
head=${nodes[0]}
srun --nodes=1 --ntasks=1 -w "$head" "$llpm" router --listen "tls/0.0.0.0:$port" $(tls_of router) \
  --actors "$actor_ids" &
router=$!
sleep 2
rm -f "$run_dir/run.key"
srun --nodes=1 --ntasks=1 -w "$head" "$llpm" train --config "$config" --run-dir "$run_dir" \
  --set transport.zenoh.actor_ids="\"$actor_ids\"" &
learner=$!
for _ in $(seq 120); do [ -s "$run_dir/run.key" ] && break; sleep 1; done
[ -s "$run_dir/run.key" ] || { echo "the learner wrote no run key" >&2; exit 1; }
# One actor per task on the other nodes; SLURM_PROCID makes the ids distinct.
srun --nodes=$((${#nodes[@]} - 1)) --exclude="$head" bash -c \
  "id=\$((100 + SLURM_PROCID)); exec $llpm actor --run @$run_dir/run.key --trust-key $run_dir/weights.pub \
     --zenoh tls/$head:$port --zenoh-client --tls-ca $tls_dir/ca.pem \
     --tls-cert $tls_dir/actor-\$id.pem --tls-key $tls_dir/actor-\$id.key --id \$id \
     --log-dir $run_dir/actors --wait-s $wait_s" &
wait "$learner"
kill "$router" 2>/dev/null || true
wait || true
