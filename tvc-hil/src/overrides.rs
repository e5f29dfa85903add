//! `--set KEY=VALUE`: a configuration key overridden on the command line (or by a campaign
//! manifest), applied to the parsed TOML document before it is read into the configuration,
//! so that an override is typed and checked exactly as the same key in the file would be.
//! Keys are dotted; a number picks an element of an array of tables (`actuator.0.motor.level`).

use toml::{Table, Value};

use crate::error::AppError;

/// One override: the dotted key and its value.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Override {
    pub(crate) key: String,
    pub(crate) value: Value,
}

/// `KEY=VALUE` as given on the command line: VALUE is a TOML value (`310`, `1.5e-3`, `true`,
/// `"text"`, `[1, 2]`); a bare word that is no TOML value is taken as a string
/// (`loop.clock=stepped`).
pub(crate) fn parse(text: &str) -> Result<Override, AppError> {
    let Some((key, raw)) = text.split_once('=') else {
        return Err(AppError::Usage(format!("--set {text}: expected KEY=VALUE")));
    };
    let (key, raw) = (key.trim(), raw.trim());
    check_key(key).map_err(|why| AppError::Usage(format!("--set {text}: {why}")))?;
    if raw.is_empty() || raw.contains('\n') {
        return Err(AppError::Usage(format!("--set {text}: expected a value after `=` on one line")));
    }
    let value = match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut table) => table.remove("v").expect("the key just parsed"),
        Err(_) if raw.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c)) => Value::String(raw.to_string()),
        Err(e) => {
            let why = e.message().to_string();
            return Err(AppError::Usage(format!("--set {text}: the value is no TOML value: {why}")));
        }
    };
    Ok(Override { key: key.to_string(), value })
}

fn check_key(key: &str) -> Result<(), String> {
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(format!("`{key}` is no dotted key (e.g. actuator.0.transmission.coulomb_n)"));
    }
    Ok(())
}

/// Apply `overrides` in order to the TOML text `text` (from `file`); returns the new text.
/// A key may name a table not in the file (it is created, as writing it there would); an
/// array element must exist; the type and the range of every value are checked when the
/// result is read, with the key named.
pub(crate) fn apply(text: &str, file: &str, overrides: &[Override]) -> Result<String, AppError> {
    let mut doc: Table = toml::from_str(text).map_err(|e| {
        AppError::Config(bench::config::ConfigError::Key {
            file: file.to_string(),
            key: "(syntax)".into(),
            reason: e.message().to_string(),
        })
    })?;
    for o in overrides {
        set(&mut doc, &o.key, o.value.clone()).map_err(|why| AppError::Usage(format!("--set {}: {why}", o.key)))?;
    }
    toml::to_string(&doc).map_err(|e| AppError::Output(format!("writing the overridden configuration: {e}")))
}

fn set(doc: &mut Table, key: &str, value: Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts.split_last().expect("a checked key has a part");
    // Work on a copy so that a refused override leaves the document as it was.
    let mut root = Value::Table(doc.clone());
    let mut here = &mut root;
    let mut walked = String::new();
    for part in path {
        walked = if walked.is_empty() { part.to_string() } else { format!("{walked}.{part}") };
        here = step(here, part, &walked)?;
    }
    match here {
        Value::Table(t) => {
            if last.parse::<usize>().is_ok() {
                return Err(format!("`{walked}` is a table, not an array: `{last}` is no key of it"));
            }
            t.insert(last.to_string(), value);
        }
        Value::Array(a) => {
            let i = index(last, a.len(), &walked)?;
            a[i] = value;
        }
        _ => return Err(format!("`{walked}` is a value, not a table")),
    }
    let Value::Table(t) = root else { unreachable!("the root is a table") };
    *doc = t;
    Ok(())
}

fn index(part: &str, len: usize, walked: &str) -> Result<usize, String> {
    let i: usize = part.parse().map_err(|_| format!("`{walked}` is an array: `{part}` must be an index"))?;
    if i >= len {
        return Err(format!("`{walked}` has {len} elements: index {i} is beyond them"));
    }
    Ok(i)
}

fn step<'a>(here: &'a mut Value, part: &str, walked: &str) -> Result<&'a mut Value, String> {
    match here {
        Value::Table(t) => Ok(t.entry(part.to_string()).or_insert_with(|| Value::Table(Table::new()))),
        Value::Array(a) => {
            let parent = walked.rsplit_once('.').map_or("", |(p, _)| p);
            let i = index(part, a.len(), parent)?;
            Ok(&mut a[i])
        }
        _ => Err(format!("`{}` is a value, not a table", walked.rsplit_once('.').map_or(walked, |(p, _)| p))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apply_one(text: &str, set: &str) -> Result<Table, String> {
        let o = parse(set).map_err(|e| e.to_string())?;
        let out = apply(text, "f.toml", &[o]).map_err(|e| e.to_string())?;
        Ok(toml::from_str(&out).unwrap())
    }

    #[test]
    fn values_are_typed_as_toml_and_land_at_their_key() {
        let text = "[loop]\nperiod_s = 0.001\n[[actuator]]\nname = \"A\"\n[[actuator]]\nname = \"B\"\n";
        let t = apply_one(text, "actuator.1.transmission.coulomb_n=310").unwrap();
        assert_eq!(t["actuator"][1]["transmission"]["coulomb_n"].as_integer(), Some(310));
        assert_eq!(t["actuator"][0].get("transmission"), None);
        let t = apply_one(text, "loop.clock=stepped").unwrap();
        assert_eq!(t["loop"]["clock"].as_str(), Some("stepped"));
        assert_eq!(t["loop"]["period_s"].as_float(), Some(0.001));
        let t = apply_one(text, "loop.period_s = 2e-3").unwrap();
        assert_eq!(t["loop"]["period_s"].as_float(), Some(0.002));
    }

    #[test]
    fn a_bad_override_names_its_key() {
        let text = "[loop]\nperiod_s = 0.001\n[[actuator]]\nname = \"A\"\n";
        for (set, wanted) in [
            ("actuator.3.name=x", "1 elements"),
            ("actuator.name=x", "must be an index"),
            ("loop.period_s.x=1", "is a value"),
            ("noequals", "KEY=VALUE"),
            ("loop..x=1", "dotted key"),
            ("loop.x=[1,", "no TOML value"),
        ] {
            let e = apply_one(text, set).unwrap_err();
            assert!(e.contains(wanted), "{set}: {e}");
        }
    }
}
