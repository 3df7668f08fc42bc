//! Parameter paths: dotted names for values of a model document.
//!
//! A segment names a key of a table (`run.dt`); in an array of tables it picks an
//! element by its `name` (`material.straw.density`, `wall.tube.motion...`), by the two
//! names of its `materials` or `types` pair, in either order
//! (`interaction.straw.q235.static_friction`, `contact.pair.a.b.rolling.model`), or by
//! index (`particles.0.count`, `gravity.2`). A plural key stands for its singular
//! (`walls.tube` = `wall.tube`, `interactions.a.b` = `interaction.a.b`).
//!
//! ```
//! let mut doc: toml::Table = toml::from_str(r#"
//!     [[interaction]]
//!     materials = ["straw", "q235"]
//!     static_friction = 0.5
//! "#).unwrap();
//! use dem_core::model::{get_path, set_path};
//! assert_eq!(get_path(&doc, "interaction.q235.straw.static_friction").unwrap().as_float(), Some(0.5));
//! set_path(&mut doc, "interactions.straw.q235.rolling_friction", toml::Value::Float(0.01)).unwrap();
//! assert_eq!(get_path(&doc, "interaction.straw.q235.rolling_friction").unwrap().as_float(), Some(0.01));
//! assert!(get_path(&doc, "interaction.straw.glass.static_friction").is_err());
//! // A table is replaced by a table (another model of a stage), never by a number.
//! let mut doc: toml::Table = toml::from_str("[contact.default]\ncohesion = { model = \"jkr\", surface_energy = 0.0 }").unwrap();
//! let sjkr: toml::Table = toml::from_str("model = \"sjkr\"\ncohesion_energy_density = 0.0").unwrap();
//! set_path(&mut doc, "contact.default.cohesion", toml::Value::Table(sjkr)).unwrap();
//! assert_eq!(get_path(&doc, "contact.default.cohesion.model").unwrap().as_str(), Some("sjkr"));
//! assert!(set_path(&mut doc, "contact.default.cohesion", toml::Value::Float(1.0)).is_err());
//! ```

use crate::error::ConfigError;

/// The value at `path`.
pub fn get_path<'a>(doc: &'a toml::Table, path: &str) -> Result<&'a toml::Value, ConfigError> {
    let segs: Vec<&str> = path.split('.').collect();
    let (mut node, mut k) = (None::<&toml::Value>, 0);
    let mut table = Some(doc);
    while k < segs.len() {
        let next = match (table, node) {
            (Some(t), _) => lookup(t, segs[k]).ok_or_else(|| missing(path, &segs[..=k], t.keys().map(String::as_str)))?,
            (None, Some(toml::Value::Array(a))) => {
                let (i, used) =
                    pick(a, &segs[k..]).ok_or_else(|| missing(path, &segs[..=k], element_names(a).iter().map(String::as_str)))?;
                k += used - 1;
                &a[i]
            }
            _ => return Err(ConfigError::invalid(path, "?", format!("`{}` holds no further keys", segs[..k].join(".")))),
        };
        node = Some(next);
        table = next.as_table();
        k += 1;
    }
    node.ok_or_else(|| ConfigError::invalid(path, "empty", "give a path such as interaction.a.b.static_friction"))
}

/// Sets the value at `path`; missing keys of tables are made (defaults made
/// explicit), array elements must exist.
pub fn set_path(doc: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), ConfigError> {
    let segs: Vec<&str> = path.split('.').collect();
    set_in_table(doc, path, &segs, 0, value)
}

fn set_in_table(t: &mut toml::Table, path: &str, segs: &[&str], k: usize, value: toml::Value) -> Result<(), ConfigError> {
    let key = canonical_key(t, segs[k]).map(str::to_string);
    if k + 1 == segs.len() {
        let key = key.unwrap_or_else(|| segs[k].to_string());
        // A table is replaced by a table only (a switched model: `cohesion = { model =
        // "sjkr", ... }` for a JKR one), an array by an array; never by a number.
        if let Some(old) = t.get(&key)
            && (old.is_table() && !value.is_table() || old.is_array() && !value.is_array())
        {
            return Err(ConfigError::invalid(
                path,
                old.to_string(),
                "names a table or array, not a value; give the path to one of its numbers",
            ));
        }
        t.insert(key, value);
        return Ok(());
    }
    // A missing table is made (a default section made explicit); the document is
    // checked again afterwards, so a wrong key is still an error.
    let key = key.unwrap_or_else(|| segs[k].to_string());
    let next = t.entry(key).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    set_in_value(next, path, segs, k + 1, value)
}

fn set_in_value(v: &mut toml::Value, path: &str, segs: &[&str], k: usize, value: toml::Value) -> Result<(), ConfigError> {
    match v {
        toml::Value::Table(t) => set_in_table(t, path, segs, k, value),
        toml::Value::Array(a) => {
            let Some((i, used)) = pick(a, &segs[k..]) else {
                return Err(missing(path, &segs[..=k], element_names(a).iter().map(String::as_str)));
            };
            if k + used == segs.len() {
                if !is_scalar(&a[i]) {
                    return Err(ConfigError::invalid(path, "a table", "give the path to one of its numbers"));
                }
                a[i] = value;
                Ok(())
            } else {
                set_in_value(&mut a[i], path, segs, k + used, value)
            }
        }
        _ => Err(ConfigError::invalid(path, v.to_string(), format!("`{}` holds no further keys", segs[..k].join(".")))),
    }
}

/// What names an element of an array of tables: its `name`, or its `materials` or
/// `types` pair (sorted, so either order is the same element), as a table holding
/// just that key.
pub(crate) fn identity(e: &toml::Value) -> Option<toml::Table> {
    let t = e.as_table()?;
    let mut id = toml::Table::new();
    if let Some(n) = t.get("name").filter(|n| n.is_str()) {
        id.insert("name".into(), n.clone());
        return Some(id);
    }
    for key in ["materials", "types"] {
        if let Some(toml::Value::Array(pair)) = t.get(key) {
            let mut pair = pair.clone();
            pair.sort_by(|a, b| a.as_str().cmp(&b.as_str()));
            id.insert(key.into(), toml::Value::Array(pair));
            return Some(id);
        }
    }
    None
}

/// Makes in `doc` the tables and named array elements that `path` passes through in
/// `full` (the document over generated content), each element holding only what
/// names it, so that [`set_path`] can then set the value there as an override.
/// Elements picked by index cannot be: false when the path picks one.
pub(crate) fn make_room(doc: &mut toml::Table, full: &toml::Table, path: &str) -> bool {
    let segs: Vec<&str> = path.split('.').collect();
    room_in_table(doc, full, &segs, 0)
}

fn room_in_table(t: &mut toml::Table, full: &toml::Table, segs: &[&str], k: usize) -> bool {
    if k + 1 >= segs.len() {
        return true;
    }
    let Some(fk) = canonical_key(full, segs[k]) else { return true };
    let key = canonical_key(t, segs[k]).unwrap_or(fk).to_string();
    match &full[fk] {
        toml::Value::Table(ft) => match t.entry(key).or_insert_with(|| toml::Value::Table(toml::Table::new())) {
            toml::Value::Table(tt) => room_in_table(tt, ft, segs, k + 1),
            _ => true,
        },
        toml::Value::Array(fa) => {
            let rest = &segs[k + 1..];
            let Some((i, used)) = pick(fa, rest) else { return true };
            let Some(id) = identity(&fa[i]).filter(|_| rest[0].parse::<usize>().is_err()) else { return false };
            let toml::Value::Array(ta) = t.entry(key).or_insert_with(|| toml::Value::Array(Vec::new())) else { return true };
            let j = match pick(ta, rest) {
                Some((j, _)) => j,
                None => {
                    ta.push(toml::Value::Table(id));
                    ta.len() - 1
                }
            };
            match (&mut ta[j], &fa[i]) {
                (toml::Value::Table(te), toml::Value::Table(fe)) => room_in_table(te, fe, segs, k + 1 + used),
                _ => true,
            }
        }
        _ => true,
    }
}

fn is_scalar(v: &toml::Value) -> bool {
    !(v.is_table() || v.is_array())
}

/// The key of `t` that `seg` names: itself, or its singular.
fn canonical_key<'a>(t: &'a toml::Table, seg: &str) -> Option<&'a str> {
    t.get_key_value(seg).or_else(|| seg.strip_suffix('s').and_then(|s| t.get_key_value(s))).map(|(k, _)| k.as_str())
}

fn lookup<'a>(t: &'a toml::Table, seg: &str) -> Option<&'a toml::Value> {
    canonical_key(t, seg).and_then(|k| t.get(k))
}

/// The element of `a` that the first segments of `segs` name, and how many they are.
fn pick(a: &[toml::Value], segs: &[&str]) -> Option<(usize, usize)> {
    if let Ok(i) = segs[0].parse::<usize>() {
        return (i < a.len()).then_some((i, 1));
    }
    if let Some(i) = a.iter().position(|e| e.get("name").and_then(|n| n.as_str()) == Some(segs[0])) {
        return Some((i, 1));
    }
    let pair = |e: &toml::Value| -> Option<(String, String)> {
        let p = e.get("materials").or_else(|| e.get("types"))?.as_array()?;
        Some((p.first()?.as_str()?.to_string(), p.get(1)?.as_str()?.to_string()))
    };
    let (x, y) = (segs[0], *segs.get(1)?);
    a.iter().position(|e| pair(e).is_some_and(|(a, b)| (a == x && b == y) || (a == y && b == x))).map(|i| (i, 2))
}

/// How the elements of `a` can be named, for messages.
fn element_names(a: &[toml::Value]) -> Vec<String> {
    a.iter()
        .enumerate()
        .map(|(i, e)| {
            if let Some(n) = e.get("name").and_then(|n| n.as_str()) {
                n.to_string()
            } else if let Some(p) = e.get("materials").or_else(|| e.get("types")).and_then(|p| p.as_array()) {
                p.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join(".")
            } else {
                i.to_string()
            }
        })
        .collect()
}

fn missing<'a>(path: &str, upto: &[&str], known: impl Iterator<Item = &'a str>) -> ConfigError {
    ConfigError::Unknown {
        field: path.into(),
        what: "parameter path segment".into(),
        name: upto.join("."),
        known: known.collect::<Vec<_>>().join(", "),
    }
}
