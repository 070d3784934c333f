//! Node parameters: a standard ROS 2 parameters file and `--ros-args`, parsed into typed
//! settings (ros2-client parses neither).
//!
//! A parameters file maps node names to `ros__parameters`:
//!
//! ```yaml
//! speed_advisor:            # the node's name, or /** for every node
//!   ros__parameters:
//!     vehicle: type1
//!     dt_s: 0.5
//! ```
//!
//! Nested maps are flattened with dots (`qos: {depth: 5}` is `qos.depth`). `--ros-args`
//! accepts `-r from:=to` (remapping, `__ns:=/x` and `__node:=name` included),
//! `-p name:=value` and `--params-file FILE`; later sources override earlier ones.
//! Pure: the caller reads the files and passes their text.

use std::collections::BTreeMap;

/// A parameter value, as YAML gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `true` / `false`.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A floating-point number.
    Double(f64),
    /// A string.
    Str(String),
}

impl ParamValue {
    /// Parses a `-p name:=value` value with YAML's scalar rules.
    pub fn parse_scalar(text: &str) -> Self {
        match serde_norway::from_str::<serde_norway::Value>(text) {
            Ok(v) => Self::from_yaml(&v).unwrap_or_else(|| ParamValue::Str(text.to_string())),
            Err(_) => ParamValue::Str(text.to_string()),
        }
    }

    fn from_yaml(v: &serde_norway::Value) -> Option<Self> {
        use serde_norway::Value;
        Some(match v {
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Number(n) if n.is_i64() => ParamValue::Int(n.as_i64()?),
            Value::Number(n) => ParamValue::Double(n.as_f64()?),
            Value::String(s) => ParamValue::Str(s.clone()),
            _ => return None,
        })
    }

    /// As a number (integers widen).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Int(i) => Some(*i as f64),
            ParamValue::Double(d) => Some(*d),
            _ => None,
        }
    }
}

/// Errors in parameters and `--ros-args`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// The file is not YAML or not shaped as a ROS 2 parameters file.
    #[error("parameters file {source_name}: {message}")]
    File {
        /// File name.
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// A `--ros-args` argument is malformed.
    #[error("--ros-args: {0}")]
    Args(String),
    /// A parameter has the wrong type or an invalid value.
    #[error("parameter `{name}` = {value}: {reason}")]
    Invalid {
        /// Parameter name.
        name: String,
        /// Its value, as text.
        value: String,
        /// What it must be.
        reason: String,
    },
    /// An unknown parameter name.
    #[error("unknown parameter `{0}`")]
    Unknown(String),
}

/// Parameters, remappings and the node's namespace and name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Parameters by dotted name.
    pub params: BTreeMap<String, ParamValue>,
    /// Topic remappings `from → to`.
    pub remap: BTreeMap<String, String>,
    /// Namespace override (`__ns`).
    pub namespace: Option<String>,
    /// Node name override (`__node`).
    pub node_name: Option<String>,
    /// Parameter files named by `--params-file`, in order (the caller reads them and calls
    /// [`RosArgs::merge_file`]).
    pub params_files: Vec<String>,
}

fn flatten(
    prefix: &str,
    v: &serde_norway::Value,
    out: &mut BTreeMap<String, ParamValue>,
    src: &str,
) -> Result<(), ParamsError> {
    use serde_norway::Value;
    match v {
        Value::Mapping(m) => {
            for (k, val) in m {
                let Some(k) = k.as_str() else {
                    return Err(ParamsError::File {
                        source_name: src.into(),
                        message: format!("non-string key under `{prefix}`"),
                    });
                };
                let name = if prefix.is_empty() {
                    k.to_string()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, val, out, src)?;
            }
            Ok(())
        }
        other => match ParamValue::from_yaml(other) {
            Some(p) => {
                out.insert(prefix.to_string(), p);
                Ok(())
            }
            None => Err(ParamsError::File {
                source_name: src.into(),
                message: format!("parameter `{prefix}` must be a bool, number or string"),
            }),
        },
    }
}

impl RosArgs {
    /// Parses the arguments after `--ros-args` (stops at `--`).
    pub fn parse(args: &[String]) -> Result<Self, ParamsError> {
        let mut out = RosArgs::default();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--" => break,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let rule = it
                        .next()
                        .ok_or_else(|| ParamsError::Args(format!("{a} needs from:=to")))?;
                    let (from, to) = rule.split_once(":=").ok_or_else(|| {
                        ParamsError::Args(format!("remapping `{rule}` is not from:=to"))
                    })?;
                    let from = from.rsplit_once(':').map_or(from, |(_, f)| f); // node:from:=to
                    match from {
                        "__ns" => out.namespace = Some(to.to_string()),
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        _ => {
                            out.remap.insert(from.to_string(), to.to_string());
                        }
                    }
                }
                "-p" | "--param" => {
                    let kv = it
                        .next()
                        .ok_or_else(|| ParamsError::Args(format!("{a} needs name:=value")))?;
                    let (k, v) = kv.split_once(":=").ok_or_else(|| {
                        ParamsError::Args(format!("parameter `{kv}` is not name:=value"))
                    })?;
                    out.params
                        .insert(k.to_string(), ParamValue::parse_scalar(v));
                }
                "--params-file" => {
                    let f = it
                        .next()
                        .ok_or_else(|| ParamsError::Args("--params-file needs a file".into()))?;
                    out.params_files.push(f.clone());
                }
                other => return Err(ParamsError::Args(format!("unknown argument `{other}`"))),
            }
        }
        Ok(out)
    }

    /// Merges a parameters file for node `node_name`: its `/**` section, then its own
    /// section (by name with or without the leading `/`). Existing entries (from `-p`)
    /// win when `cli_wins` is set.
    pub fn merge_file(
        &mut self,
        text: &str,
        source_name: &str,
        node_name: &str,
        cli_wins: bool,
    ) -> Result<(), ParamsError> {
        let doc: serde_norway::Value =
            serde_norway::from_str(text).map_err(|e| ParamsError::File {
                source_name: source_name.into(),
                message: e.to_string(),
            })?;
        let Some(top) = doc.as_mapping() else {
            return Err(ParamsError::File {
                source_name: source_name.into(),
                message: "top level must map node names".into(),
            });
        };
        let mut found = BTreeMap::new();
        let bare = node_name.trim_start_matches('/');
        for key in ["/**", bare, &format!("/{bare}")] {
            let Some(section) = top.get(serde_norway::Value::String(key.to_string())) else {
                continue;
            };
            let Some(params) = section.get("ros__parameters") else {
                return Err(ParamsError::File {
                    source_name: source_name.into(),
                    message: format!("section `{key}` has no ros__parameters"),
                });
            };
            flatten("", params, &mut found, source_name)?;
        }
        for (k, v) in found {
            if !(cli_wins && self.params.contains_key(&k)) {
                self.params.insert(k, v);
            }
        }
        Ok(())
    }

    /// The topic name after remapping.
    pub fn topic(&self, name: &str) -> String {
        self.remap
            .get(name)
            .cloned()
            .unwrap_or_else(|| name.to_string())
    }
}

/// Resolves a topic name against a namespace the way ROS 2 does: absolute names stay,
/// relative ones are put under the namespace (`/` or `/a/b`).
pub fn resolve_topic(namespace: &str, name: &str) -> String {
    if name.starts_with('/') {
        return name.to_string();
    }
    let ns = namespace.trim_end_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else if ns.starts_with('/') {
        format!("{ns}/{name}")
    } else {
        format!("/{ns}/{name}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn topics_resolve_against_the_namespace() {
        assert_eq!(super::resolve_topic("/", "stop_target"), "/stop_target");
        assert_eq!(
            super::resolve_topic("/car1", "stop_target"),
            "/car1/stop_target"
        );
        assert_eq!(super::resolve_topic("car1/", "x"), "/car1/x");
        assert_eq!(
            super::resolve_topic("/car1", "/diagnostics"),
            "/diagnostics"
        );
    }

    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn ros_args_remap_params_and_namespace() {
        let a = RosArgs::parse(&args("--ros-args -r /stop:=/adas/stop -r __ns:=/car1 -p dt_s:=0.25 -p vehicle:=type2 -p use_sim_time:=true -p n:=3")).unwrap();
        assert_eq!(a.topic("/stop"), "/adas/stop");
        assert_eq!(a.topic("/other"), "/other");
        assert_eq!(a.namespace.as_deref(), Some("/car1"));
        assert_eq!(a.params["dt_s"], ParamValue::Double(0.25));
        assert_eq!(a.params["vehicle"], ParamValue::Str("type2".into()));
        assert_eq!(a.params["use_sim_time"], ParamValue::Bool(true));
        assert_eq!(a.params["n"], ParamValue::Int(3));
        assert!(matches!(
            RosArgs::parse(&args("-p novalue")),
            Err(ParamsError::Args(_))
        ));
        assert!(matches!(
            RosArgs::parse(&args("-r")),
            Err(ParamsError::Args(_))
        ));
        assert!(matches!(
            RosArgs::parse(&args("--bogus")),
            Err(ParamsError::Args(_))
        ));
    }

    #[test]
    fn params_file_sections_and_precedence() {
        let text = "/**:\n  ros__parameters:\n    dt_s: 1.0\n    qos:\n      depth: 5\nspeed_advisor:\n  ros__parameters:\n    dt_s: 0.5\n    map: type3\nother:\n  ros__parameters:\n    map: type9\n";
        let mut a = RosArgs::parse(&args("-p map:=type4")).unwrap();
        a.merge_file(text, "p.yaml", "speed_advisor", true).unwrap();
        assert_eq!(
            a.params["dt_s"],
            ParamValue::Double(0.5),
            "own section overrides /**"
        );
        assert_eq!(a.params["qos.depth"], ParamValue::Int(5));
        assert_eq!(a.params["map"], ParamValue::Str("type4".into()), "-p wins");
        let e = RosArgs::default()
            .merge_file(
                "speed_advisor:\n  params: {}\n",
                "q.yaml",
                "speed_advisor",
                true,
            )
            .unwrap_err();
        assert!(e.to_string().contains("ros__parameters"), "{e}");
        let e = RosArgs::default()
            .merge_file(": : :", "r.yaml", "x", true)
            .unwrap_err();
        assert!(e.to_string().contains("r.yaml"), "{e}");
        let e = RosArgs::default()
            .merge_file(
                "x:\n  ros__parameters:\n    l: [1, 2]\n",
                "s.yaml",
                "x",
                true,
            )
            .unwrap_err();
        assert!(e.to_string().contains("`l`"), "{e}");
    }
}
