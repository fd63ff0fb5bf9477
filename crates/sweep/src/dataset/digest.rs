//! Digests of what a dataset holds: the values of a table row by row in case order, and the
//! set of case ids.

use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::{DataType, Schema};

use super::schema::VOLATILE_COLUMNS;
use crate::hash::Hasher;

/// A digest of a table's values row by row (independent of how rows are split into batches or
/// files), leaving out [`VOLATILE_COLUMNS`].
pub struct ValueDigest {
    h: Hasher,
    /// Rows digested.
    pub rows: u64,
}

impl ValueDigest {
    /// Starts with the schema's names and types.
    pub fn new(schema: &Schema) -> ValueDigest {
        let mut h = Hasher::default();
        for f in schema.fields() {
            if !VOLATILE_COLUMNS.contains(&f.name().as_str()) {
                h.update(format!("{}:{:?};", f.name(), f.data_type()).as_bytes());
            }
        }
        ValueDigest { h, rows: 0 }
    }

    /// Adds every row of `batch`.
    pub fn add(&mut self, batch: &RecordBatch) {
        let schema = batch.schema();
        let cols: Vec<&ArrayRef> = schema
            .fields()
            .iter()
            .zip(batch.columns())
            .filter(|(f, _)| !VOLATILE_COLUMNS.contains(&f.name().as_str()))
            .map(|(_, c)| c)
            .collect();
        let mut buf = Vec::with_capacity(1024);
        for i in 0..batch.num_rows() {
            buf.clear();
            for c in &cols {
                if c.is_null(i) {
                    buf.push(0);
                    continue;
                }
                buf.push(1);
                match c.data_type() {
                    DataType::UInt64 => {
                        buf.extend(c.as_primitive::<UInt64Type>().value(i).to_le_bytes())
                    }
                    DataType::UInt32 => {
                        buf.extend(c.as_primitive::<UInt32Type>().value(i).to_le_bytes())
                    }
                    DataType::Int64 => {
                        buf.extend(c.as_primitive::<Int64Type>().value(i).to_le_bytes())
                    }
                    DataType::Float64 => {
                        buf.extend(c.as_primitive::<Float64Type>().value(i).to_bits().to_le_bytes())
                    }
                    DataType::Boolean => buf.push(u8::from(c.as_boolean().value(i))),
                    DataType::Utf8 => {
                        let s = c.as_string::<i32>().value(i);
                        buf.extend((s.len() as u64).to_le_bytes());
                        buf.extend(s.as_bytes());
                    }
                    DataType::List(_) => {
                        let l = c.as_list::<i32>().value(i);
                        let v = l.as_primitive::<Float32Type>();
                        buf.extend((v.len() as u64).to_le_bytes());
                        for x in v.values() {
                            buf.extend(x.to_bits().to_le_bytes());
                        }
                    }
                    other => buf.extend(format!("{other:?}").as_bytes()),
                }
            }
            self.h.update(&buf);
            self.rows += 1;
        }
    }

    /// Hex digest.
    pub fn finish(self) -> String {
        self.h.finish_hex()
    }
}

/// SHA-256 over the sorted case ids, one per line.
pub fn case_id_digest<'a>(ids: impl IntoIterator<Item = &'a str>) -> String {
    let mut v: Vec<&str> = ids.into_iter().collect();
    v.sort_unstable();
    let mut h = Hasher::default();
    for id in v {
        h.update(id.as_bytes());
        h.update(b"\n");
    }
    h.finish_hex()
}
