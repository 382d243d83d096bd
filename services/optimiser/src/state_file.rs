//! The state file of `rover solve --state STATE.json`:
//!
//! ```json
//! {"contact_angles_deg": [0, 0, 0, 0, 0, 0], "bogie_deg": [0, 0], "fork_deg": 0,
//!  "roll_deg": 0, "pitch_deg": 10}
//! ```
//!
//! Angles in degrees, relative to the body; contact angles in wheel order (front, left_front,
//! left_rear, right_front, right_rear, rear). Every field is required and unknown fields are
//! rejected. Errors name the field: a missing field, a wrong type or length, `NaN`/`Infinity`
//! (not JSON, but accepted by the parser only to be reported by name) or `null`. Range checks
//! happen in [`crate::RoverModel::validate`], whose errors use the same field names.

use crate::model::RoverState;
use serde_json::Value;
use shm_types::{WHEELS, Wheel};
use std::fmt;

/// Fields of the state file, in order.
pub const FIELDS: [&str; 5] = [
    "contact_angles_deg",
    "bogie_deg",
    "fork_deg",
    "roll_deg",
    "pitch_deg",
];

/// A state file that cannot be read as a state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateFileError {
    /// The field at fault (as written in the file, with an index for arrays), if known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for StateFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.field {
            Some(field) => write!(f, "{field}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for StateFileError {}

fn err(field: impl Into<String>, message: impl Into<String>) -> StateFileError {
    StateFileError {
        field: Some(field.into()),
        message: message.into(),
    }
}

/// Replaces the non-JSON tokens `NaN`, `Infinity`, `-Infinity` (any case, also `inf`, `nan`)
/// outside strings by strings, so the parser accepts them and the field can be named.
fn quote_non_finite(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 16);
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    let mut in_string = false;
    while i < chars.len() {
        let c = chars[i];
        if in_string {
            out.push(c);
            if c == '\\' && i + 1 < chars.len() {
                out.push(chars[i + 1]);
                i += 2;
                continue;
            }
            if c == '"' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        if c == '"' {
            in_string = true;
            out.push(c);
            i += 1;
            continue;
        }
        let neg = c == '-' && i + 1 < chars.len() && chars[i + 1].is_ascii_alphabetic();
        if c.is_ascii_alphabetic() || neg {
            let start = i;
            i += usize::from(neg);
            while i < chars.len() && chars[i].is_ascii_alphanumeric() {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            let bare = word.trim_start_matches('-').to_ascii_lowercase();
            if matches!(bare.as_str(), "nan" | "inf" | "infinity") {
                out.push('"');
                out.push_str(&word);
                out.push('"');
            } else {
                out.push_str(&word);
            }
            continue;
        }
        out.push(c);
        i += 1;
    }
    out
}

fn number(field: &str, v: &Value) -> Result<f64, StateFileError> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| err(field, format!("{n} is not a finite number"))),
        Value::String(s) => {
            let bare = s.trim_start_matches('-').to_ascii_lowercase();
            if matches!(bare.as_str(), "nan" | "inf" | "infinity") {
                Err(err(field, format!("{s} is not a finite number")))
            } else {
                Err(err(
                    field,
                    format!("expected a number, found the string \"{s}\""),
                ))
            }
        }
        Value::Null => Err(err(field, "expected a number, found null")),
        other => Err(err(
            field,
            format!("expected a number, found {}", kind(other)),
        )),
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn array<const N: usize>(
    field: &str,
    v: &Value,
    label: impl Fn(usize) -> String,
) -> Result<[f64; N], StateFileError> {
    let Value::Array(items) = v else {
        return Err(err(
            field,
            format!("expected an array of {N} numbers, found {}", kind(v)),
        ));
    };
    if items.len() != N {
        return Err(err(
            field,
            format!("expected {N} numbers, found {}", items.len()),
        ));
    }
    let mut out = [0.0; N];
    for (i, item) in items.iter().enumerate() {
        out[i] = number(&format!("{field}[{i}] ({})", label(i)), item)?;
    }
    Ok(out)
}

/// Parses a state file's text.
pub fn parse(text: &str) -> Result<RoverState, StateFileError> {
    let value: Value =
        serde_json::from_str(&quote_non_finite(text)).map_err(|e| StateFileError {
            field: None,
            message: format!("not valid JSON: {e}"),
        })?;
    let Value::Object(map) = value else {
        return Err(StateFileError {
            field: None,
            message: format!(
                "expected a JSON object with the fields {}, found {}",
                FIELDS.join(", "),
                kind(&value)
            ),
        });
    };
    if let Some(k) = map.keys().find(|k| !FIELDS.contains(&k.as_str())) {
        return Err(err(
            k.as_str(),
            format!("unknown field; expected {}", FIELDS.join(", ")),
        ));
    }
    let get = |name: &str| {
        map.get(name)
            .ok_or_else(|| err(name, "missing field (every field is required)"))
    };
    let contact: [f64; WHEELS] = array(FIELDS[0], get(FIELDS[0])?, |i| {
        Wheel::ALL[i].name().to_string()
    })?;
    let bogie: [f64; 2] = array(FIELDS[1], get(FIELDS[1])?, |i| {
        if i == 0 { "left" } else { "right" }.to_string()
    })?;
    let fork = number(FIELDS[2], get(FIELDS[2])?)?;
    let roll = number(FIELDS[3], get(FIELDS[3])?)?;
    let pitch = number(FIELDS[4], get(FIELDS[4])?)?;
    Ok(RoverState::from_degrees(contact, bogie, fork, roll, pitch))
}

/// The state file text of a state (degrees).
pub fn to_json(s: &RoverState) -> String {
    let v = serde_json::json!({
        "contact_angles_deg": s.contact_angle.map(f64::to_degrees),
        "bogie_deg": s.bogie.map(f64::to_degrees),
        "fork_deg": s.fork.to_degrees(),
        "roll_deg": s.roll.to_degrees(),
        "pitch_deg": s.pitch.to_degrees(),
    });
    v.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"contact_angles_deg": [1, 2, 3, 4, 5, 6], "bogie_deg": [7, -8],
        "fork_deg": 9, "roll_deg": -1.5, "pitch_deg": 10}"#;

    #[test]
    fn reads_a_state() {
        let s = parse(GOOD).expect("valid");
        assert!((s.contact_angle[5] - 6f64.to_radians()).abs() < 1e-15);
        assert!((s.bogie[1] + 8f64.to_radians()).abs() < 1e-15);
        assert!((s.pitch - 10f64.to_radians()).abs() < 1e-15);
        let again = parse(&to_json(&s)).expect("round trip");
        assert!((again.fork - s.fork).abs() < 1e-15);
    }

    #[test]
    fn errors_name_the_field() {
        let missing = GOOD.replace(r#""fork_deg": 9,"#, "");
        assert_eq!(
            parse(&missing).unwrap_err().field.as_deref(),
            Some("fork_deg")
        );
        let nan = GOOD.replace("\"roll_deg\": -1.5", "\"roll_deg\": NaN");
        let e = parse(&nan).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("roll_deg"), "{e}");
        let inf = GOOD.replace("[7, -8]", "[7, -Infinity]");
        let e = parse(&inf).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("bogie_deg[1] (right)"), "{e}");
        let short = GOOD.replace("[1, 2, 3, 4, 5, 6]", "[1, 2, 3]");
        let e = parse(&short).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("contact_angles_deg"), "{e}");
        let null = GOOD.replace("[1, 2, 3, 4, 5, 6]", "[1, 2, null, 4, 5, 6]");
        let e = parse(&null).unwrap_err();
        assert_eq!(
            e.field.as_deref(),
            Some("contact_angles_deg[2] (left_rear)"),
            "{e}"
        );
        let extra = GOOD.replace("\"fork_deg\"", "\"yaw_deg\": 0, \"fork_deg\"");
        assert_eq!(parse(&extra).unwrap_err().field.as_deref(), Some("yaw_deg"));
        // A string containing "NaN" is left alone by the tokeniser.
        let s = GOOD.replace("\"pitch_deg\": 10", "\"pitch_deg\": \"NaN value\"");
        let e = parse(&s).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("pitch_deg"));
        assert!(e.message.contains("string"), "{e}");
        assert!(parse("[1, 2]").unwrap_err().field.is_none());
    }
}
