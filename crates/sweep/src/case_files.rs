//! One case's files, for `gearsim simulate --out DIR`: `signals.parquet` (a row per output
//! sample: `t_s` and one Float64 column per signal), `features.parquet` (one row, the feature
//! columns a sweep writes) and `config.toml` (the fully resolved config). Every file is written
//! under a temporary name, fsynced and renamed.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, cast::AsArray, types::Float64Type};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::metadata::KeyValue;

use gearsim_core::features::Feature;
use gearsim_core::signals::SignalBuffer;

use crate::SweepError;
use crate::dataset::{GEARSIM_VERSION, PartWriter, write_atomic};

/// Rows per row group of `signals.parquet` (about 8 MB per group for the preset's 16 signals).
const SIGNAL_ROW_GROUP: usize = 65_536;

fn unit_meta(unit: &str) -> std::collections::HashMap<String, String> {
    std::collections::HashMap::from([("unit".to_string(), unit.to_string())])
}

fn provenance(config_json: &str, units: BTreeMap<String, String>) -> Vec<KeyValue> {
    vec![
        KeyValue::new("gearsim.version".into(), GEARSIM_VERSION.to_string()),
        KeyValue::new("gearsim.config".into(), config_json.to_string()),
        KeyValue::new(
            "gearsim.units".into(),
            serde_json::to_string(&units).expect("units serialise"),
        ),
    ]
}

/// Writes `signals.parquet`: `t_s` \[s\] then every signal, units in the columns' field
/// metadata and in the file's `gearsim.units` key-value metadata.
pub fn write_signals(
    path: &Path,
    buf: &SignalBuffer,
    config_json: &str,
) -> Result<u64, SweepError> {
    let mut fields =
        vec![Field::new("t_s", DataType::Float64, false).with_metadata(unit_meta("s"))];
    let mut units = BTreeMap::from([("t_s".to_string(), "s".to_string())]);
    for s in &buf.signals {
        fields.push(Field::new(&s.name, DataType::Float64, false).with_metadata(unit_meta(s.unit)));
        units.insert(s.name.clone(), s.unit.to_string());
    }
    let schema = Arc::new(Schema::new(fields));
    let mut w =
        PartWriter::create(path, schema.clone(), provenance(config_json, units), SIGNAL_ROW_GROUP)?;
    let n = buf.t_s.len();
    let mut start = 0;
    while start < n {
        let end = (start + SIGNAL_ROW_GROUP).min(n);
        let mut cols: Vec<ArrayRef> =
            vec![Arc::new(Float64Array::from(buf.t_s[start..end].to_vec()))];
        cols.extend(
            buf.columns
                .iter()
                .map(|c| Arc::new(Float64Array::from(c[start..end].to_vec())) as ArrayRef),
        );
        let batch =
            RecordBatch::try_new(schema.clone(), cols).map_err(|e| SweepError::data(path, e))?;
        w.write(&batch)?;
        start = end;
    }
    Ok(w.finish_and_publish()?.0)
}

/// Writes `features.parquet`: one row, one Float64 column per feature.
pub fn write_features(
    path: &Path,
    features: &[Feature],
    config_json: &str,
) -> Result<(), SweepError> {
    let fields: Vec<Field> = features
        .iter()
        .map(|f| Field::new(&f.name, DataType::Float64, true).with_metadata(unit_meta(&f.unit)))
        .collect();
    let units = features.iter().map(|f| (f.name.clone(), f.unit.clone())).collect();
    let schema = Arc::new(Schema::new(fields));
    let cols: Vec<ArrayRef> =
        features.iter().map(|f| Arc::new(Float64Array::from(vec![f.value])) as ArrayRef).collect();
    let batch =
        RecordBatch::try_new(schema.clone(), cols).map_err(|e| SweepError::data(path, e))?;
    let mut w = PartWriter::create(path, schema, provenance(config_json, units), 1)?;
    w.write(&batch)?;
    w.finish_and_publish()?;
    Ok(())
}

/// Writes `config.toml` atomically.
pub fn write_config(path: &Path, toml_text: &str) -> Result<(), SweepError> {
    write_atomic(path, toml_text.as_bytes())
}

/// Reads every Float64 column of a Parquet file: `(names, columns)`.
pub fn read_columns(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), SweepError> {
    let file = File::open(path).map_err(|e| SweepError::io(path, e))?;
    let reader =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| SweepError::data(path, e))?;
    let names: Vec<String> = reader.schema().fields().iter().map(|f| f.name().clone()).collect();
    let mut cols = vec![Vec::new(); names.len()];
    for batch in reader.build().map_err(|e| SweepError::data(path, e))? {
        let batch = batch.map_err(|e| SweepError::data(path, e))?;
        for (c, out) in batch.columns().iter().zip(&mut cols) {
            out.extend(c.as_primitive::<Float64Type>().values().iter().copied());
        }
    }
    Ok((names, cols))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearsim_core::{Model, presets, solver};

    #[test]
    fn signals_read_back_bit_for_bit() {
        let mut cfg = presets::paper();
        cfg.sim.t_end_s = 0.02;
        cfg.sim.steady_start_s = 0.0;
        let (model, _) = Model::new(&cfg).unwrap();
        let mut buf = SignalBuffer::default();
        solver::simulate(&model, &mut buf).unwrap();
        let dir = std::env::temp_dir().join(format!("gearsim-case-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("signals.parquet");
        let rows = write_signals(&path, &buf, "{}").unwrap();
        assert_eq!(rows as usize, buf.t_s.len());
        let (names, cols) = read_columns(&path).unwrap();
        assert_eq!(names[0], "t_s");
        assert_eq!(
            &names[1..],
            buf.signals.iter().map(|s| s.name.clone()).collect::<Vec<_>>().as_slice()
        );
        assert_eq!(cols[0], buf.t_s);
        for (a, b) in cols[1..].iter().zip(&buf.columns) {
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        assert!(
            !std::fs::read_dir(&dir).unwrap().any(|e| e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains("tmp"))
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
