//! A canonical binary encoding for key parts.
//!
//! Every value is written as a tag byte followed by a length-prefixed body, so distinct values
//! never share an encoding. Object keys are sorted by their UTF-8 bytes, whatever the order of
//! the map that produced them; floats are written as IEEE-754 bits with `-0.0` folded into `0.0`.
//! Nothing here depends on `Debug` output, hash-map order, paths, times or thread counts.

use serde_json::Value;

/// Appends canonical encodings to a byte buffer.
#[derive(Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// An empty encoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes written so far.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }

    /// A tagged unsigned integer.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.buf.push(b'u');
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A tagged string, length-prefixed.
    pub fn str(&mut self, s: &str) -> &mut Self {
        self.buf.push(b's');
        self.buf.extend_from_slice(&(s.len() as u64).to_le_bytes());
        self.buf.extend_from_slice(s.as_bytes());
        self
    }

    /// Raw fixed-size bytes (a digest), tagged.
    pub fn bytes32(&mut self, b: &[u8; 32]) -> &mut Self {
        self.buf.push(b'h');
        self.buf.extend_from_slice(b);
        self
    }

    /// A list header: tag and element count. The caller writes the elements.
    pub fn list(&mut self, len: usize) -> &mut Self {
        self.buf.push(b'l');
        self.buf.extend_from_slice(&(len as u64).to_le_bytes());
        self
    }

    /// An optional value header.
    pub fn option(&mut self, present: bool) -> &mut Self {
        self.buf.push(if present { b'S' } else { b'N' });
        self
    }

    /// A JSON-like value, with object keys sorted.
    pub fn value(&mut self, v: &Value) -> &mut Self {
        match v {
            Value::Null => self.buf.push(b'0'),
            Value::Bool(b) => {
                self.buf.push(b'b');
                self.buf.push(u8::from(*b));
            }
            Value::Number(n) => {
                if let Some(i) = n.as_u64() {
                    self.buf.push(b'+');
                    self.buf.extend_from_slice(&i.to_le_bytes());
                } else if let Some(i) = n.as_i64() {
                    self.buf.push(b'-');
                    self.buf.extend_from_slice(&i.to_le_bytes());
                } else {
                    let f = n.as_f64().unwrap_or(f64::NAN);
                    let f = if f == 0.0 { 0.0 } else { f };
                    self.buf.push(b'f');
                    self.buf.extend_from_slice(&f.to_bits().to_le_bytes());
                }
            }
            Value::String(s) => {
                self.str(s);
            }
            Value::Array(items) => {
                self.list(items.len());
                for item in items {
                    self.value(item);
                }
            }
            Value::Object(map) => {
                let mut keys: Vec<&String> = map.keys().collect();
                keys.sort();
                self.buf.push(b'm');
                self.buf
                    .extend_from_slice(&(keys.len() as u64).to_le_bytes());
                for k in keys {
                    self.str(k);
                    self.value(&map[k]);
                }
            }
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn enc(v: &Value) -> Vec<u8> {
        let mut e = Encoder::new();
        e.value(v);
        e.finish()
    }

    #[test]
    fn object_key_order_does_not_matter() {
        let a: Value = serde_json::from_str(r#"{"a":1,"b":{"x":2.5,"y":[1,2]}}"#).unwrap();
        let b: Value = serde_json::from_str(r#"{"b":{"y":[1,2],"x":2.5},"a":1}"#).unwrap();
        assert_eq!(enc(&a), enc(&b));
    }

    #[test]
    fn distinct_values_have_distinct_encodings() {
        let vals = [
            json!(null),
            json!(false),
            json!(true),
            json!(0),
            json!(-1),
            json!(0.5),
            json!(""),
            json!("0"),
            json!([]),
            json!([[]]),
            json!({}),
            json!({"": null}),
            json!(["ab"]),
            json!(["a", "b"]),
        ];
        for (i, a) in vals.iter().enumerate() {
            for (j, b) in vals.iter().enumerate() {
                if i != j {
                    assert_ne!(enc(a), enc(b), "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn negative_zero_folds() {
        assert_eq!(enc(&json!(-0.0)), enc(&json!(0.0)));
    }
}
