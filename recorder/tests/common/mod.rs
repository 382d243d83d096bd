//! Helpers shared by the recorder's integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use serde_json::Value;

/// A path under the test target directory, one directory per test, the file removed (the
/// directory is left for the recorder to create). Reruns overwrite the files of the last run.
pub fn temp_path(test: &str, file: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("recorder-tests")
        .join(test)
        .join(file);
    let _ = std::fs::remove_file(&path);
    path
}

/// Checks `value` against the subset of JSON Schema the recorder generates (type, enum,
/// minimum/maximum, properties/required, items/minItems/maxItems), and that every field of an
/// object is listed in `properties`. Returns the first violation.
pub fn validate(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            other => return Err(format!("{at}: bad type keyword {other}")),
        };
        let ok = types.iter().any(|t| match *t {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "string" => value.is_string(),
            "integer" => value.is_i64() || value.is_u64(),
            // The recorder's convention: a non-finite number is recorded as null.
            "number" => value.is_number() || value.is_null(),
            "null" => value.is_null(),
            "boolean" => value.is_boolean(),
            _ => false,
        });
        if !ok {
            return Err(format!("{at}: {value} is not of type {types:?}"));
        }
    }
    if let Some(allowed) = schema.get("enum").and_then(Value::as_array)
        && !allowed.contains(value)
    {
        return Err(format!("{at}: {value} is not one of {allowed:?}"));
    }
    if let (Some(min), Some(v)) = (
        schema.get("minimum").and_then(Value::as_f64),
        value.as_f64(),
    ) && v < min
    {
        return Err(format!("{at}: {v} < minimum {min}"));
    }
    if let (Some(max), Some(v)) = (
        schema.get("maximum").and_then(Value::as_f64),
        value.as_f64(),
    ) && v > max
    {
        return Err(format!("{at}: {v} > maximum {max}"));
    }
    if let Value::Object(fields) = value {
        let props = schema
            .get("properties")
            .and_then(Value::as_object)
            .ok_or_else(|| format!("{at}: object schema without properties"))?;
        for key in schema
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let key = key.as_str().unwrap_or_default();
            if !fields.contains_key(key) {
                return Err(format!("{at}: required field {key} missing"));
            }
        }
        for (key, v) in fields {
            let sub = props
                .get(key)
                .ok_or_else(|| format!("{at}: field {key} not in the schema"))?;
            validate(sub, v, &format!("{at}/{key}"))?;
        }
    }
    if let Value::Array(items) = value {
        let len = items.len() as u64;
        if let Some(min) = schema.get("minItems").and_then(Value::as_u64)
            && len < min
        {
            return Err(format!("{at}: {len} items < minItems {min}"));
        }
        if let Some(max) = schema.get("maxItems").and_then(Value::as_u64)
            && len > max
        {
            return Err(format!("{at}: {len} items > maxItems {max}"));
        }
        if let Some(sub) = schema.get("items") {
            for (i, v) in items.iter().enumerate() {
                validate(sub, v, &format!("{at}/{i}"))?;
            }
        }
    }
    Ok(())
}

/// Checks that Foxglove's JSON Schema parser (`parseJsonSchema` of its MCAP support) accepts
/// `schema`: objects with `properties`; every field typed by one of boolean, string, number,
/// integer, object, array; array items typed by one of those except array; `oneOf` only of
/// numeric constants. Returns the first field it would refuse.
pub fn foxglove_accepts(schema: &Value, at: &str) -> Result<(), String> {
    if schema.get("type").and_then(Value::as_str) != Some("object") {
        return Err(format!("{at}: not an object schema"));
    }
    let props = schema
        .get("properties")
        .and_then(Value::as_object)
        .ok_or_else(|| format!("{at}: no properties"))?;
    for (name, field) in props {
        let at = format!("{at}.{name}");
        if let Some(one_of) = field.get("oneOf").and_then(Value::as_array) {
            if one_of
                .iter()
                .all(|alt| alt.get("const").is_some_and(Value::is_number))
            {
                continue;
            }
            return Err(format!("{at}: oneOf of non-numeric constants"));
        }
        match field.get("type").and_then(Value::as_str) {
            Some("boolean" | "string" | "number" | "integer") => {}
            Some("object") => foxglove_accepts(field, &at)?,
            Some("array") => {
                let items = field
                    .get("items")
                    .ok_or_else(|| format!("{at}: no items"))?;
                match items.get("type").and_then(Value::as_str) {
                    Some("boolean" | "string" | "number" | "integer") => {}
                    Some("object") => foxglove_accepts(items, &at)?,
                    other => return Err(format!("{at}: array items of type {other:?}")),
                }
            }
            _ => return Err(format!("{at}: type {}", field["type"])),
        }
    }
    Ok(())
}
