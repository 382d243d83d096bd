//! Comparing the payloads of two runs with the wall clock taken out.
//!
//! Two lockstep runs with the same launch file and seed must record the same payloads, apart from
//! fields that come from the wall clock or the process table: [`WALL_CLOCK_FIELDS`].
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::ReadError> {
//! use recorder::{payloads_without_stamps, first_difference, read_trace};
//!
//! let a = read_trace("runs/a.mcap".as_ref())?;
//! let b = read_trace("runs/b.mcap".as_ref())?;
//! let topic = shm_types::SIM_TRUTH.name;
//! let diff = first_difference(&payloads_without_stamps(&a, topic), &payloads_without_stamps(&b, topic));
//! assert!(diff.is_none(), "{topic}: {diff:?}");
//! # Ok(()) }
//! ```

use serde_json::Value;

use crate::reader::Trace;

/// JSON pointers of the fields that differ between identical lockstep runs: the monotonic stamps,
/// the producer incarnation (process id) and the optimiser's wall-clock solve time.
pub const WALL_CLOCK_FIELDS: [&str; 4] = [
    "/header/stamp_ns",
    "/header/origin_ns",
    "/header/incarnation",
    "/solve_ns",
];

/// The payloads of `topic`, in file order, with [`WALL_CLOCK_FIELDS`] removed.
pub fn payloads_without_stamps(trace: &Trace, topic: &str) -> Vec<Value> {
    trace
        .messages(topic)
        .iter()
        .map(|m| without_stamps(&m.value))
        .collect()
}

/// `value` with [`WALL_CLOCK_FIELDS`] removed (those it has).
pub fn without_stamps(value: &Value) -> Value {
    let mut value = value.clone();
    for pointer in WALL_CLOCK_FIELDS {
        let (parent, key) = pointer.rsplit_once('/').unwrap_or(("", pointer));
        if let Some(Value::Object(map)) = value.pointer_mut(parent) {
            map.remove(key);
        }
    }
    value
}

/// Where two payload sequences first differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// Index of the first differing message (or the length of the shorter sequence).
    pub index: usize,
    /// JSON pointer of the first differing field inside it (empty when a message is missing).
    pub pointer: String,
    /// The value on the left (`None`: absent).
    pub left: Option<Value>,
    /// The value on the right (`None`: absent).
    pub right: Option<Value>,
}

/// The first difference between two payload sequences, or `None` if they are equal.
pub fn first_difference(left: &[Value], right: &[Value]) -> Option<Difference> {
    for (index, (l, r)) in left.iter().zip(right).enumerate() {
        if l != r {
            let (pointer, left, right) = diff_value(l, r, String::new());
            return Some(Difference {
                index,
                pointer,
                left,
                right,
            });
        }
    }
    (left.len() != right.len()).then(|| {
        let index = left.len().min(right.len());
        Difference {
            index,
            pointer: String::new(),
            left: left.get(index).cloned(),
            right: right.get(index).cloned(),
        }
    })
}

/// The first differing leaf of two unequal values.
fn diff_value(l: &Value, r: &Value, at: String) -> (String, Option<Value>, Option<Value>) {
    match (l, r) {
        (Value::Object(a), Value::Object(b)) => {
            for (key, av) in a {
                let path = format!("{at}/{key}");
                match b.get(key) {
                    Some(bv) if bv == av => {}
                    Some(bv) => return diff_value(av, bv, path),
                    None => return (path, Some(av.clone()), None),
                }
            }
            let key = b.keys().find(|k| !a.contains_key(*k)).cloned();
            let key = key.unwrap_or_default();
            let right = b.get(&key).cloned();
            (format!("{at}/{key}"), None, right)
        }
        (Value::Array(a), Value::Array(b)) => {
            for (i, (av, bv)) in a.iter().zip(b).enumerate() {
                if av != bv {
                    return diff_value(av, bv, format!("{at}/{i}"));
                }
            }
            let i = a.len().min(b.len());
            (format!("{at}/{i}"), a.get(i).cloned(), b.get(i).cloned())
        }
        _ => (at, Some(l.clone()), Some(r.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn removes_only_wall_clock_fields() {
        let v = json!({"header": {"tick": 3, "stamp_ns": 1, "origin_ns": 2, "incarnation": 9},
                       "solve_ns": 5, "mu": 0.5});
        assert_eq!(
            without_stamps(&v),
            json!({"header": {"tick": 3}, "mu": 0.5})
        );
        let plain = json!({"time_s": 1.0});
        assert_eq!(without_stamps(&plain), plain);
    }

    #[test]
    fn finds_first_difference() {
        let a = vec![json!({"x": [1, 2]}), json!({"x": [1, 2], "y": 0})];
        let mut b = a.clone();
        assert_eq!(first_difference(&a, &b), None);
        b[1]["x"][1] = json!(3);
        let d = first_difference(&a, &b).unwrap();
        assert_eq!((d.index, d.pointer.as_str()), (1, "/x/1"));
        assert_eq!((d.left, d.right), (Some(json!(2)), Some(json!(3))));
        let d = first_difference(&a, &a[..1]).unwrap();
        assert_eq!((d.index, d.right), (1, None));
    }
}
