//! A structured mutation of safetensors files (policies, reward models, checkpoints): the
//! JSON header is parsed, one of its nodes is changed (a number, a string, a shape, an
//! offset, a metadata entry, or a node of the JSON held in a metadata string such as the
//! `mlp` entry's layer sizes), and the header is written back with its length prefix, so
//! that the decoder's semantic checks are reached rather than its JSON parser's.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Number, Value};

/// Numbers worth putting in a shape, an offset or a size.
const NUMBERS: [f64; 12] = [
    0.0,
    1.0,
    -1.0,
    2.0,
    3.0,
    100_000.0,
    2_147_483_648.0,
    4_294_967_296.0,
    9_007_199_254_740_992.0,
    1.8446744073709552e19,
    1e300,
    0.5,
];

/// Strings worth putting in a metadata value or a dtype.
const STRINGS: [&str; 16] = [
    "",
    "NaN",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e40",
    "1e-320",
    "18446744073709551616",
    "discrete:0",
    "discrete:1",
    "continuous:0",
    "continuous:100000000",
    "F16",
    "I64",
    "1,2,",
];

/// Mutates `input` in place if it is a safetensors file whose header parses; otherwise
/// leaves it alone.
pub fn mutate(rng: &mut ChaCha8Rng, input: &mut Vec<u8>) {
    let Some(len) = input
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    else {
        return;
    };
    let Some(end) = usize::try_from(len).ok().and_then(|n| n.checked_add(8)) else {
        return;
    };
    let Some(Ok(mut header)) = input.get(8..end).map(serde_json::from_slice::<Value>) else {
        return;
    };
    let nodes = count(&header);
    let mut k = rng.random_range(0..nodes);
    visit(&mut header, &mut k, rng);
    let Ok(mut text) = serde_json::to_vec(&header) else {
        return;
    };
    while text.len() % 8 != 0 {
        text.push(b' ');
    }
    let data = input.split_off(end);
    input.clear();
    input.extend_from_slice(&(text.len() as u64).to_le_bytes());
    input.extend_from_slice(&text);
    input.extend_from_slice(&data);
}

fn count(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count).sum(),
        Value::Object(m) => m.values().map(count).sum(),
        _ => 0,
    }
}

/// Mutates the `k`-th node in depth-first order; true once done.
fn visit(v: &mut Value, k: &mut usize, rng: &mut ChaCha8Rng) -> bool {
    if *k == 0 {
        change(v, rng);
        return true;
    }
    *k -= 1;
    match v {
        Value::Array(a) => a.iter_mut().any(|x| visit(x, k, rng)),
        Value::Object(m) => m.values_mut().any(|x| visit(x, k, rng)),
        _ => false,
    }
}

fn number(rng: &mut ChaCha8Rng) -> Value {
    let x = NUMBERS[rng.random_range(0..NUMBERS.len())];
    if x.fract() == 0.0 && (0.0..1.8e19).contains(&x) {
        Value::Number(Number::from(x as u64))
    } else if x.fract() == 0.0 && x < 0.0 {
        Value::Number(Number::from(x as i64))
    } else {
        Number::from_f64(x).map_or(Value::Null, Value::Number)
    }
}

fn change(v: &mut Value, rng: &mut ChaCha8Rng) {
    match v {
        Value::String(s) => {
            if let Ok(mut inner) = serde_json::from_str::<Value>(s) {
                if inner.is_object() || inner.is_array() {
                    let mut k = rng.random_range(0..count(&inner));
                    visit(&mut inner, &mut k, rng);
                    *s = inner.to_string();
                    return;
                }
            }
            match rng.random_range(0..4) {
                0 if s.contains(',') => {
                    let mut parts: Vec<&str> = s.split(',').collect();
                    let at = rng.random_range(0..parts.len());
                    match rng.random_range(0..3) {
                        0 => {
                            parts.remove(at);
                        }
                        1 => parts.insert(at, parts[at]),
                        _ => parts[at] = STRINGS[rng.random_range(0..4)],
                    }
                    *s = parts.join(",");
                }
                1 => s.push_str(STRINGS[rng.random_range(0..STRINGS.len())]),
                _ => *s = STRINGS[rng.random_range(0..STRINGS.len())].to_string(),
            }
        }
        Value::Number(_) => *v = number(rng),
        Value::Array(a) => match rng.random_range(0..4) {
            0 => {
                a.pop();
            }
            1 if !a.is_empty() => {
                let x = a[rng.random_range(0..a.len())].clone();
                a.push(x);
            }
            2 => a.push(number(rng)),
            _ => a.clear(),
        },
        Value::Object(m) => {
            let keys: Vec<String> = m.keys().cloned().collect();
            if keys.is_empty() {
                return;
            }
            let key = &keys[rng.random_range(0..keys.len())];
            if rng.random_bool(0.5) {
                m.remove(key);
            } else if let Some(x) = m.get(key).cloned() {
                m.insert(format!("{key}x"), x);
            }
        }
        Value::Bool(_) | Value::Null => *v = number(rng),
    }
}
