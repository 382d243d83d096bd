//! `--set dotted.key=value` overrides applied to the parsed TOML table.

use crate::ConfigError;
use toml::{Table, Value};

/// Applies one `dotted.key=value` override. The value uses TOML syntax (`3`, `0.5`, `true`,
/// `"text"`, `[1, 2]`); a bare word that is not valid TOML is taken as a string, so
/// `controller.mode=speed` works. `process.<name>.<field>` addresses the `[[process]]` entry
/// with that name.
pub fn apply_override(table: &mut Table, spec: &str) -> Result<(), ConfigError> {
    let err = |message: String| ConfigError::Override {
        overrides: spec.to_string(),
        message,
    };
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| err("expected dotted.key=value".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(err("empty key segment".into()));
    }
    let value = parse_value(raw);
    let parts: Vec<&str> = key.split('.').collect();
    if parts[0] == "process" {
        return set_process(table, &parts[1..], value).map_err(err);
    }
    let mut cur = table;
    for p in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        cur = entry
            .as_table_mut()
            .ok_or_else(|| err(format!("`{p}` is not a table")))?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

fn parse_value(raw: &str) -> Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}

fn set_process(table: &mut Table, parts: &[&str], value: Value) -> Result<(), String> {
    let [name, field] = parts else {
        return Err("expected process.<name>.<field>".into());
    };
    let list = table
        .get_mut("process")
        .and_then(Value::as_array_mut)
        .ok_or("the launch file has no [[process]] entries")?;
    let entry = list
        .iter_mut()
        .filter_map(Value::as_table_mut)
        .find(|t| t.get("name").and_then(Value::as_str) == Some(name))
        .ok_or_else(|| format!("no [[process]] named `{name}`"))?;
    entry.insert(field.to_string(), value);
    Ok(())
}
