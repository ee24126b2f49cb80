//! The grid file of `llpm experiment`: envs × methods (and variants) × trajectory counts ×
//! seeds, with each method's tuned settings per env (`[tuned.METHOD]`, chosen on other
//! seeds, `tuned_seeds`), read from TOML and checked, each error naming the file and the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use llpm_proxy::Method;
use llpm_sim::EnvName;
use serde::Deserialize;

use super::cell::Cell;
use llpm_core::config::load_run_config;

/// A grid file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// The file cannot be read.
    #[error("{path:?}: {source}")]
    Read {
        /// The grid file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML, an unknown key, or a value of the wrong type.
    #[error("{path:?}: {message}")]
    Parse {
        /// The grid file.
        path: PathBuf,
        /// The TOML parser's message (it names the key and the line).
        message: String,
    },
    /// A key whose value is not allowed.
    #[error("{path:?}: `{key}`: {message}")]
    Invalid {
        /// The grid file.
        path: PathBuf,
        /// The key, e.g. `envs` or `variants.no-prior.methods`.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// The grid file as written: top-level keys and `[variants.NAME]` tables.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    envs: Vec<String>,
    methods: Vec<String>,
    trajectories: Vec<usize>,
    seeds: Vec<u64>,
    #[serde(default)]
    steps: BTreeMap<String, usize>,
    /// A config file (relative to the grid file) every cell starts from instead of its env's
    /// shipped config, e.g. configs/car-hardware.toml; the grid's one env must be its env.
    #[serde(default)]
    config: Option<PathBuf>,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    variants: BTreeMap<String, VariantFile>,
    #[serde(default)]
    tuned_seeds: Vec<u64>,
    /// `[tuned.METHOD]`: `all = [...]` and `ENV = [...]` lists of `--set` overrides.
    #[serde(default)]
    tuned: BTreeMap<String, BTreeMap<String, Vec<String>>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantFile {
    methods: Vec<String>,
    #[serde(default)]
    set: Vec<String>,
}

/// An ablation row: extra overrides for some methods.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Its name (`[variants.NAME]`), part of the cells' directory names.
    pub name: String,
    /// The methods it adds cells for.
    pub methods: Vec<Method>,
    /// Its `--set` overrides (after the grid's own).
    pub set: Vec<String>,
}

/// One method's tuned settings (`[tuned.METHOD]`): the `--set` overrides its cells get in
/// every env (`all`) and in one env (`ENV`), in that order, before any variant's.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuned {
    /// The method.
    pub method: Method,
    /// Overrides for every env (`all`).
    pub all: Vec<String>,
    /// Overrides for one env.
    pub per_env: Vec<(EnvName, Vec<String>)>,
}

impl Tuned {
    /// The overrides of `env`'s cells: `all`, then the env's own.
    pub fn sets(&self, env: EnvName) -> impl Iterator<Item = &String> {
        let own = self.per_env.iter().filter(move |(e, _)| *e == env);
        self.all.iter().chain(own.flat_map(|(_, set)| set))
    }
}

/// A checked grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The file it came from.
    pub path: PathBuf,
    /// Envs.
    pub envs: Vec<EnvName>,
    /// Methods (each without a variant).
    pub methods: Vec<Method>,
    /// Expert trajectory counts.
    pub trajectories: Vec<usize>,
    /// Run seeds.
    pub seeds: Vec<u64>,
    /// Step budget per env (each env's `[train] total_steps` where absent).
    pub steps: Vec<(EnvName, usize)>,
    /// `--set` overrides of every cell.
    pub set: Vec<String>,
    /// The config file every cell starts from (`config`, resolved against the grid file's
    /// directory), instead of each env's shipped config.
    pub config: Option<PathBuf>,
    /// Ablation variants.
    pub variants: Vec<Variant>,
    /// The seeds the tuned settings were chosen on (none of the grid's).
    pub tuned_seeds: Vec<u64>,
    /// Tuned settings per method.
    pub tuned: Vec<Tuned>,
}

fn names<T: Copy>(all: &[T], name: fn(T) -> &'static str) -> String {
    all.iter().map(|&x| name(x)).collect::<Vec<_>>().join(", ")
}

impl Grid {
    /// Reads and checks the grid file at `path`.
    ///
    /// # Errors
    /// A [`GridError`] naming the file and the key: unreadable, not TOML, an unknown key, an
    /// empty list, an unknown env or method (with the valid names), a repeated entry, a
    /// `set` entry without `=`, a variant name unfit for a directory, `[tuned.METHOD]`
    /// tables without `tuned_seeds` or with an unknown method or env, `tuned_seeds` that
    /// share a seed with `seeds` (a grid must not report the seeds it was tuned on).
    pub fn read(path: &Path) -> Result<Self, GridError> {
        let text = std::fs::read_to_string(path).map_err(|source| GridError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks grid TOML `text`; `path` names it in errors.
    ///
    /// # Errors
    /// As [`Grid::read`].
    pub fn parse(text: &str, path: &Path) -> Result<Self, GridError> {
        let file: GridFile = toml::from_str(text).map_err(|e| GridError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let invalid = |key: &str, message: String| GridError::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            message,
        };
        let env_names = names(&EnvName::ALL, EnvName::as_str);
        let method_names = names(&Method::ALL, Method::as_str);
        let env = |key: &str, name: &str| {
            name.parse::<EnvName>().map_err(|_| {
                invalid(
                    key,
                    format!("unknown env {name:?}, expected one of {env_names}"),
                )
            })
        };
        let method = |key: &str, name: &str| {
            name.parse::<Method>().map_err(|_| {
                invalid(
                    key,
                    format!("unknown method {name:?}, expected one of {method_names}"),
                )
            })
        };
        let nonempty_unique = |key: &str, items: Vec<String>| -> Result<(), GridError> {
            if items.is_empty() {
                return Err(invalid(
                    key,
                    "empty list, expected at least one entry".into(),
                ));
            }
            for (i, item) in items.iter().enumerate() {
                if items[..i].contains(item) {
                    return Err(invalid(key, format!("{item} is listed twice")));
                }
            }
            Ok(())
        };
        let sets = |key: &str, set: &[String]| -> Result<(), GridError> {
            match set.iter().find(|s| !s.contains('=')) {
                Some(bad) => Err(invalid(
                    key,
                    format!("{bad:?}: expected key.path=value, as `llpm train --set` takes"),
                )),
                None => Ok(()),
            }
        };

        nonempty_unique("envs", file.envs.clone())?;
        nonempty_unique("methods", file.methods.clone())?;
        nonempty_unique(
            "trajectories",
            file.trajectories.iter().map(|k| k.to_string()).collect(),
        )?;
        nonempty_unique("seeds", file.seeds.iter().map(|s| s.to_string()).collect())?;
        if file.trajectories.contains(&0) {
            return Err(invalid(
                "trajectories",
                "0 trajectories: expected counts ≥ 1".into(),
            ));
        }
        let envs = file
            .envs
            .iter()
            .map(|n| env("envs", n))
            .collect::<Result<Vec<_>, _>>()?;
        let methods = file
            .methods
            .iter()
            .map(|n| method("methods", n))
            .collect::<Result<Vec<_>, _>>()?;
        let mut steps = Vec::new();
        for (name, &n) in &file.steps {
            let key = format!("steps.{name}");
            let e = env(&key, name)?;
            if !envs.contains(&e) {
                return Err(invalid(
                    &key,
                    format!(
                        "{name} is not one of the grid's envs ({})",
                        file.envs.join(", ")
                    ),
                ));
            }
            if n == 0 {
                return Err(invalid(&key, "0 steps: expected a budget ≥ 1".into()));
            }
            steps.push((e, n));
        }
        sets("set", &file.set)?;
        let config = match &file.config {
            None => None,
            Some(c) => {
                let resolved = path.parent().unwrap_or(Path::new("")).join(c);
                let base = load_run_config(None, Some(&resolved), &[])
                    .map_err(|e| invalid("config", format!("{e:#}")))?;
                if envs != [base.env.name] {
                    return Err(invalid(
                        "config",
                        format!(
                            "{} is a config of env {}: the grid's envs must be [\"{}\"], not {:?}",
                            resolved.display(),
                            base.env.name.as_str(),
                            base.env.name.as_str(),
                            file.envs
                        ),
                    ));
                }
                Some(resolved)
            }
        };
        let mut variants = Vec::new();
        for (name, v) in file.variants {
            let key = format!("variants.{name}");
            let fit = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
            if !fit {
                return Err(invalid(
                    &key,
                    "a variant name may hold only ASCII letters, digits, `-` and `_` (it names directories)"
                        .into(),
                ));
            }
            let methods_key = format!("{key}.methods");
            nonempty_unique(&methods_key, v.methods.clone())?;
            let methods = v
                .methods
                .iter()
                .map(|n| method(&methods_key, n))
                .collect::<Result<Vec<_>, _>>()?;
            sets(&format!("{key}.set"), &v.set)?;
            variants.push(Variant {
                name,
                methods,
                set: v.set,
            });
        }
        let mut tuned = Vec::new();
        if !file.tuned.is_empty() && file.tuned_seeds.is_empty() {
            return Err(invalid(
                "tuned_seeds",
                "missing: a grid with [tuned.METHOD] tables names the seeds they were chosen on"
                    .into(),
            ));
        }
        if let Some(seed) = file.tuned_seeds.iter().find(|s| file.seeds.contains(s)) {
            return Err(invalid(
                "tuned_seeds",
                format!("seed {seed} is also one of the grid's seeds: a grid must not report the seeds it was tuned on"),
            ));
        }
        for (name, table) in file.tuned {
            let key = format!("tuned.{name}");
            let method = method(&key, &name)?;
            let mut t = Tuned {
                method,
                all: Vec::new(),
                per_env: Vec::new(),
            };
            for (env_name, set) in table {
                let key = format!("{key}.{env_name}");
                sets(&key, &set)?;
                if env_name == "all" {
                    t.all = set;
                } else {
                    let e = env(&key, &env_name).map_err(|_| {
                        invalid(
                            &key,
                            format!(
                                "unknown env {env_name:?}, expected `all` or one of {env_names}"
                            ),
                        )
                    })?;
                    t.per_env.push((e, set));
                }
            }
            tuned.push(t);
        }
        Ok(Self {
            path: path.to_path_buf(),
            envs,
            methods,
            trajectories: file.trajectories,
            seeds: file.seeds,
            steps,
            set: file.set,
            config,
            variants,
            tuned_seeds: file.tuned_seeds,
            tuned,
        })
    }

    /// Every cell of the grid under `out`, in order: env, then method (its plain cells, then
    /// its variants'), trajectories, seed. A cell's overrides are the grid's `set`, its
    /// method's tuned ones for its env, then its variant's. Each cell's run config is built
    /// and validated once here, so that a bad `set` (an unknown key or a value out of
    /// range) fails before anything runs.
    ///
    /// # Errors
    /// [`GridError::Invalid`] naming the `set` key (the grid's, the tuned table's or the
    /// variant's) whose overrides do not make a valid run config.
    pub fn cells(&self, out: &Path) -> Result<Vec<Cell>, GridError> {
        let mut rows: Vec<(Method, Option<&Variant>)> = Vec::new();
        let mut methods = self.methods.clone();
        for v in &self.variants {
            for m in &v.methods {
                if !methods.contains(m) {
                    methods.push(*m);
                }
            }
        }
        for m in methods {
            if self.methods.contains(&m) {
                rows.push((m, None));
            }
            for v in self.variants.iter().filter(|v| v.methods.contains(&m)) {
                rows.push((m, Some(v)));
            }
        }
        let mut cells = Vec::new();
        for &env in &self.envs {
            let base = load_run_config(Some(env.as_str()), self.config.as_deref(), &self.set)
                .map_err(|e| GridError::Invalid {
                    path: self.path.clone(),
                    key: "set".into(),
                    message: format!("{e:#}"),
                })?;
            let steps = self
                .steps
                .iter()
                .find(|(e, _)| *e == env)
                .map_or(base.train.total_steps, |&(_, n)| n);
            for &(method, variant) in &rows {
                for &trajectories in &self.trajectories {
                    for &seed in &self.seeds {
                        let mut set = self.set.clone();
                        let tuned = self.tuned.iter().find(|t| t.method == method);
                        if let Some(t) = tuned {
                            set.extend(t.sets(env).cloned());
                        }
                        if let Some(v) = variant {
                            set.extend(v.set.iter().cloned());
                            set.push(format!("train.variant={}", v.name));
                        }
                        let cell = Cell::new(
                            out,
                            env,
                            method,
                            variant.map(|v| v.name.clone()),
                            trajectories,
                            seed,
                            steps,
                            set,
                        )
                        .with_config(self.config.clone());
                        let checked = cell.expected_config().and_then(|c| c.validate());
                        checked.map_err(|e| GridError::Invalid {
                            path: self.path.clone(),
                            key: match (variant, tuned) {
                                (Some(v), _) => format!("variants.{}.set", v.name),
                                (None, Some(_)) => format!("tuned.{}", method.as_str()),
                                (None, None) => "set".into(),
                            },
                            message: format!("{e:#}"),
                        })?;
                        cells.push(cell);
                    }
                }
            }
        }
        Ok(cells)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Grid, GridError> {
        Grid::parse(text, Path::new("grid.toml"))
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    const OK: &str = r#"
envs = ["car", "acrobot"]
methods = ["llpm", "gaifo"]
trajectories = [2, 10]
seeds = [100, 101]
set = ["proxy.updates=200"]
[steps]
car = 5000
[variants.no-prior]
methods = ["llpm"]
set = ["proxy.quadratic_prior=0"]
"#;

    #[test]
    fn a_grid_expands_into_cells_with_variants() {
        let grid = parse(OK).unwrap();
        let cells = grid.cells(Path::new("out")).unwrap();
        // 2 envs × (llpm, llpm+no-prior, gaifo) × 2 trajectories × 2 seeds.
        assert_eq!(cells.len(), 2 * 3 * 2 * 2);
        let names: Vec<String> = cells.iter().map(|c| c.dir.display().to_string()).collect();
        assert_eq!(names[0], "out/car/llpm/k2/seed100");
        assert_eq!(names[4], "out/car/llpm+no-prior/k2/seed100");
        assert_eq!(names[8], "out/car/gaifo/k2/seed100");
        assert_eq!(cells[0].steps, 5000);
        // acrobot takes its shipped budget.
        assert_eq!(cells[12].steps, 300_000);
        let config = cells[4].expected_config().unwrap();
        assert_eq!(config.proxy.quadratic_prior, 0.0);
        assert_eq!(config.proxy.updates, 200);
        assert_eq!(config.train.variant.as_deref(), Some("no-prior"));
    }

    #[test]
    fn a_config_file_is_every_cells_base_and_must_be_of_the_grids_env() {
        // Tests run in the crate's directory; the path is the grid file's (here: none).
        let text = "config = \"../configs/car-hardware-ii.toml\"\nenvs = [\"car\"]\n\
                    methods = [\"llpm\"]\ntrajectories = [10]\nseeds = [100]\n";
        let grid = parse(text).unwrap();
        let cells = grid.cells(Path::new("out")).unwrap();
        let config = cells[0].expected_config().unwrap();
        assert_eq!(config.env.car.path, llpm_sim::PathName::PathIi);
        assert_eq!(config.env.car.params, llpm_sim::CarParamSet::Hardware);
        // Its [scores] and budget are the file's (its 400 000 steps).
        assert_eq!(config.scores.unwrap().random_return, -141.455238767913);
        assert_eq!(cells[0].steps, 400_000);
        let args = cells[0].train_args().join(" ");
        assert!(
            args.contains("--config ../configs/car-hardware-ii.toml"),
            "{args}"
        );
        let wrong = parse(&text.replace("[\"car\"]", "[\"acrobot\"]")).unwrap_err();
        assert!(wrong.to_string().contains("env car"), "{wrong}");
        let missing = parse(&text.replace("car-hardware-ii", "nope")).unwrap_err();
        assert!(missing.to_string().contains("`config`"), "{missing}");
    }

    #[test]
    fn tuned_settings_reach_their_methods_cells_in_their_envs_before_variants() {
        let text = format!(
            "tuned_seeds = [0, 1, 2]\n{OK}\
             [variants.strong]\nmethods = [\"gaifo\"]\nset = [\"gaifo.lr=0.01\"]\n\
             [tuned.gaifo]\nall = [\"gaifo.normalize_reward=true\", \"gaifo.lr=0.001\"]\n\
             car = [\"gaifo.grad_penalty=10\"]\n"
        );
        let grid = parse(&text).unwrap();
        let cells = grid.cells(Path::new("out")).unwrap();
        let config = |dir: &str| {
            let cell = cells
                .iter()
                .find(|c| c.dir == Path::new(dir))
                .unwrap_or_else(|| panic!("no cell {dir}"));
            cell.expected_config().unwrap()
        };
        let car = config("out/car/gaifo/k2/seed100");
        assert!(car.gaifo.normalize_reward);
        assert_eq!((car.gaifo.lr, car.gaifo.grad_penalty), (1e-3, 10.0));
        let acrobot = config("out/acrobot/gaifo/k2/seed101");
        assert!(acrobot.gaifo.normalize_reward);
        assert_eq!((acrobot.gaifo.lr, acrobot.gaifo.grad_penalty), (1e-3, 0.0));
        // A variant's overrides come after the tuned ones.
        let strong = config("out/car/gaifo+strong/k2/seed100");
        assert_eq!((strong.gaifo.lr, strong.gaifo.grad_penalty), (0.01, 10.0));
        // Other methods are untouched.
        let llpm = config("out/car/llpm/k2/seed100");
        assert!(!llpm.gaifo.normalize_reward);
        // The commands `--list` prints carry them.
        let cell = cells
            .iter()
            .find(|c| c.dir == Path::new("out/car/gaifo/k2/seed100"))
            .unwrap();
        let args = cell.train_args().join(" ");
        assert!(args.contains("--set gaifo.grad_penalty=10"), "{args}");
    }

    #[test]
    fn tuned_tables_name_their_seeds_and_never_the_grids() {
        let e = err(&format!("{OK}[tuned.gaifo]\nall = [\"gaifo.lr=0.001\"]\n"));
        assert!(e.contains("`tuned_seeds`: missing"), "{e}");
        let e = err(&format!(
            "tuned_seeds = [0, 101]\n{OK}[tuned.gaifo]\nall = [\"gaifo.lr=0.001\"]\n"
        ));
        assert!(e.contains("`tuned_seeds`") && e.contains("seed 101"), "{e}");
        let e = err(&format!(
            "tuned_seeds = [0]\n{OK}[tuned.gaif]\nall = [\"gaifo.lr=0.001\"]\n"
        ));
        assert!(
            e.contains("`tuned.gaif`") && e.contains("unknown method"),
            "{e}"
        );
        let e = err(&format!(
            "tuned_seeds = [0]\n{OK}[tuned.gaifo]\ncart = [\"gaifo.lr=0.001\"]\n"
        ));
        assert!(
            e.contains("`tuned.gaifo.cart`") && e.contains("`all`"),
            "{e}"
        );
        let e = err(&format!(
            "tuned_seeds = [0]\n{OK}[tuned.gaifo]\ncar = [\"gaifo.lr\"]\n"
        ));
        assert!(e.contains("`tuned.gaifo.car`"), "{e}");
        let grid = parse(&format!(
            "tuned_seeds = [0]\n{OK}[tuned.gaifo]\ncar = [\"gaifo.grad_penalty=-1\"]\n"
        ))
        .unwrap();
        let e = grid.cells(Path::new("out")).unwrap_err().to_string();
        assert!(
            e.contains("`tuned.gaifo`") && e.contains("grad_penalty"),
            "{e}"
        );
    }

    #[test]
    fn bad_grids_name_the_key() {
        let e = err(
            "envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\nseeds = [1]\nsteeps = 3\n",
        );
        assert!(e.contains("grid.toml") && e.contains("steeps"), "{e}");
        let e = err("envs = [\"cart\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\nseeds = [1]\n");
        assert!(
            e.contains("`envs`") && e.contains("cart") && e.contains("walker-standing"),
            "{e}"
        );
        let e = err("envs = [\"car\"]\nmethods = [\"lpm\"]\ntrajectories = [2]\nseeds = [1]\n");
        assert!(e.contains("`methods`") && e.contains("true-reward"), "{e}");
        let e = err("envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = []\nseeds = [1]\n");
        assert!(e.contains("`trajectories`: empty list"), "{e}");
        let e = err("envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\n");
        assert!(e.contains("seeds"), "{e}");
        let e = err(&format!(
            "{OK}\n[variants.x]\nmethods = [\"llpm\"]\nsett = []\n"
        ));
        assert!(e.contains("sett"), "{e}");
        let e = err("envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\nseeds = [1]\n[steps]\nacrobot = 5\n");
        assert!(e.contains("`steps.acrobot`"), "{e}");
        let grid = parse(
            "envs = [\"car\"]\nmethods = [\"llpm\"]\ntrajectories = [2]\nseeds = [1]\nset = [\"proxy.nope=1\"]\n",
        )
        .unwrap();
        let e = grid.cells(Path::new("out")).unwrap_err().to_string();
        assert!(e.contains("`set`") && e.contains("nope"), "{e}");
    }
}
