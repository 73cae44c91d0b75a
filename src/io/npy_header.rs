//! The header of a `.npy` file: a Python dict literal such as
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }`, parsed without trusting it.

/// The fields of an `.npy` header that the readers use.
pub(crate) struct Header {
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<usize>,
}

/// A value of the header's Python dict literal.
enum Value {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// Parse the header dict, e.g. `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }`.
pub(crate) fn parse_header(text: &str) -> Result<Header, String> {
    let mut p = HeaderParser {
        chars: text.trim().chars().collect(),
        pos: 0,
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    p.expect('{')?;
    loop {
        p.skip_ws();
        if p.eat('}') {
            break;
        }
        let key = match p.value()? {
            Value::Str(k) => k,
            _ => return Err("malformed header: a key is not a string".into()),
        };
        p.expect(':')?;
        let value = p.value()?;
        match (key.as_str(), value) {
            ("descr", Value::Str(s)) => descr = Some(s),
            ("fortran_order", Value::Bool(b)) => fortran = Some(b),
            ("shape", Value::Tuple(t)) => shape = Some(t),
            ("descr" | "fortran_order" | "shape", _) => {
                return Err(format!(
                    "malformed header: unexpected value of `{key}` (structured dtypes are not supported)"
                ));
            }
            _ => {}
        }
        p.skip_ws();
        if !p.eat(',') {
            p.expect('}')?;
            break;
        }
    }
    Ok(Header {
        descr: descr.ok_or("malformed header: no `descr`")?,
        fortran_order: fortran.ok_or("malformed header: no `fortran_order`")?,
        shape: shape.ok_or("malformed header: no `shape`")?,
    })
}

struct HeaderParser {
    chars: Vec<char>,
    pos: usize,
}

impl HeaderParser {
    fn skip_ws(&mut self) {
        while self.chars.get(self.pos).is_some_and(|c| c.is_whitespace()) {
            self.pos += 1;
        }
    }

    fn eat(&mut self, c: char) -> bool {
        self.skip_ws();
        if self.chars.get(self.pos) == Some(&c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: char) -> Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!(
                "malformed header: expected `{c}` at character {}",
                self.pos
            ))
        }
    }

    fn value(&mut self) -> Result<Value, String> {
        self.skip_ws();
        match self.chars.get(self.pos).copied() {
            Some(q @ ('\'' | '"')) => {
                self.pos += 1;
                let start = self.pos;
                while self.chars.get(self.pos).is_some_and(|&c| c != q) {
                    self.pos += 1;
                }
                if self.pos >= self.chars.len() {
                    return Err("malformed header: unterminated string".into());
                }
                let s: String = self.chars[start..self.pos].iter().collect();
                self.pos += 1;
                Ok(Value::Str(s))
            }
            Some('(') => {
                self.pos += 1;
                let mut dims = Vec::new();
                loop {
                    if self.eat(')') {
                        break;
                    }
                    self.skip_ws();
                    let start = self.pos;
                    while self.chars.get(self.pos).is_some_and(|c| c.is_ascii_digit()) {
                        self.pos += 1;
                    }
                    let digits: String = self.chars[start..self.pos].iter().collect();
                    // Python 2 headers may write longs as `3L`.
                    self.eat('L');
                    let dim = digits
                        .parse::<usize>()
                        .map_err(|_| "malformed header: bad `shape`".to_string())?;
                    dims.push(dim);
                    if !self.eat(',') {
                        self.expect(')')?;
                        break;
                    }
                }
                Ok(Value::Tuple(dims))
            }
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.pos;
                while self
                    .chars
                    .get(self.pos)
                    .is_some_and(|c| c.is_ascii_alphanumeric())
                {
                    self.pos += 1;
                }
                let word: String = self.chars[start..self.pos].iter().collect();
                match word.as_str() {
                    "True" => Ok(Value::Bool(true)),
                    "False" => Ok(Value::Bool(false)),
                    _ => Err(format!("malformed header: unexpected `{word}`")),
                }
            }
            _ => Err(format!(
                "malformed header: unexpected character at {} (structured dtypes are not supported)",
                self.pos
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_written_headers_parse() {
        let h = parse_header("{'descr': '<f8', 'fortran_order': False, 'shape': (4L, 3L), }    ")
            .expect("parse");
        assert_eq!(h.shape, vec![4, 3]);
        assert_eq!(h.descr, "<f8");
        let h = parse_header("{\"shape\": (), \"fortran_order\": True, \"descr\": \">f4\"}")
            .expect("parse");
        assert!(h.shape.is_empty());
        assert!(h.fortran_order);
    }
}
