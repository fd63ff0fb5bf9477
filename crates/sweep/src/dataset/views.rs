//! Split views: the cases table cut by split side into `DIR.splits/<config>/<side>.parquet`, so
//! Hugging Face `load_dataset(DIR)` gives `train`, `validation` and `test` (its splits are
//! files, not a column). One config per split column: `cases` for `split`, one per scheme for
//! `split_<scheme>`. Written only when the dataset is complete, as copies of the case rows
//! (the cases table is small: one row per case); the waveforms are not copied.
//!
//! They live beside `DIR`, not in it, for the reason the waveforms do: a `DIR/**/*.parquet` glob
//! (DuckDB, Polars) matches `_` folders too and would count every case twice. Each file is
//! written under a name of its writer's own and renamed into place, so writers that finish
//! together (shards of an array) never interleave bytes; a complete dataset gives them the same
//! rows.

use std::fs;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::UInt64Type;
use arrow_array::{BooleanArray, RecordBatch};

use super::dir::DatasetDir;
use super::parts::{PartWriter, open_part, sort_by_index};
use super::schema::{Layout, TABLE_CASES};
use crate::error::SweepError;
use crate::spec::Sweep;
use crate::spec::split::{SPLITS, Scheme, Sides};

/// The Hugging Face name of each side of [`SPLITS`] (`val` is `validation` on the Hub).
pub const HF_SIDES: [&str; SPLITS.len()] = ["train", "validation", "test"];

/// The config of the `split` column.
pub const DEFAULT_CONFIG: &str = "cases";

/// One Hugging Face config backed by split views.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Its config name: `cases` (the `split` column) or a scheme's name.
    pub config: String,
    /// Its folder under `DIR.splits/`.
    pub folder: String,
    /// The Hugging Face sides that hold rows, with their row counts, in train/validation/test
    /// order.
    pub sides: Vec<(&'static str, usize)>,
}

/// `DIR.splits`, the sibling of the dataset's root.
pub fn views_root(dir: &DatasetDir) -> PathBuf {
    super::dir::sibling(dir.root(), "splits")
}

/// The split columns to cut by: (config, folder, sides), the `split` column first.
fn columns(sweep: &Sweep) -> Vec<(String, String, Sides)> {
    let mut out = vec![(DEFAULT_CONFIG.to_string(), "split".to_string(), sweep.splits())];
    for (scheme, sides) in sweep.scheme_splits() {
        out.push((scheme.name().to_string(), scheme.name().to_string(), sides));
    }
    out
}

/// Writes the views when every case of the spec has its row (parts in `skip` left out) and
/// returns them; otherwise writes nothing and returns none (and, when no other writer is
/// live, removes views of an earlier generation, which would no longer match).
pub fn write_views(
    dir: &DatasetDir,
    sweep: &Sweep,
    skip: &[PathBuf],
    others_live: bool,
) -> Result<Vec<View>, SweepError> {
    let root = views_root(dir);
    let index = dir.index(&sweep.hash, skip)?;
    if index.cases.len() as u64 != sweep.plan.len() || !index.duplicates.is_empty() {
        if !others_live {
            remove_views(&root)?;
            super::baseline::remove(dir)?;
        }
        return Ok(Vec::new());
    }
    let rows = read_all(&index.parts)?;
    let Some(rows) = rows else { return Ok(Vec::new()) };
    let layout = Layout::new(sweep);
    super::baseline::write(dir, sweep, &rows, &layout)?;
    let idx = rows.column(0).as_primitive::<UInt64Type>();
    let mut views = Vec::new();
    for (config, folder, sides) in columns(sweep) {
        let folder_path = root.join(&folder);
        crate::safe_io::ensure_dir(&folder_path)?;
        let mut view = View { config, folder, sides: Vec::new() };
        for (k, hf) in HF_SIDES.iter().enumerate() {
            let mask: BooleanArray = idx
                .values()
                .iter()
                .map(|&i| Some(sides.get(i as usize).copied().flatten() == Some(k as u8)))
                .collect();
            let part = arrow_select::filter::filter_record_batch(&rows, &mask)
                .map_err(|e| SweepError::data(&folder_path, e))?;
            let path = folder_path.join(format!("{hf}.parquet"));
            if part.num_rows() == 0 {
                if fs::symlink_metadata(&path).is_ok() {
                    fs::remove_file(&path).map_err(|e| SweepError::io(&path, e))?;
                }
                continue;
            }
            let kv = layout.key_values(TABLE_CASES, "splits");
            write_view(&path, kv, &part, sweep.run.row_group_cases)?;
            view.sides.push((hf, part.num_rows()));
        }
        if !view.sides.is_empty() {
            views.push(view);
        }
    }
    Ok(views)
}

/// Removes the files views are written as (`<folder>/<side>.parquet` of every folder a spec
/// can have), then those folders and the root where they are left empty: nothing else, so a
/// folder of the same name that holds anything of the user's keeps it.
fn remove_views(root: &Path) -> Result<(), SweepError> {
    let folders = std::iter::once("split").chain(Scheme::ALL.iter().map(|s| s.name()));
    for folder in folders {
        let dir = root.join(folder);
        for side in HF_SIDES {
            let path = dir.join(format!("{side}.parquet"));
            if fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
                fs::remove_file(&path).map_err(|e| SweepError::io(&path, e))?;
            }
        }
        // Not empty (or not there): left as it is.
        let _ = fs::remove_dir(&dir);
    }
    let _ = fs::remove_dir(root);
    Ok(())
}

/// Every row of `parts`, sorted by case index; `None` when there are none.
fn read_all(parts: &[PathBuf]) -> Result<Option<RecordBatch>, SweepError> {
    let mut batches = Vec::new();
    let mut schema = None;
    for path in parts {
        let b = open_part(path)?;
        schema.get_or_insert_with(|| b.schema().clone());
        let reader = b.with_batch_size(8192).build().map_err(|e| SweepError::data(path, e))?;
        for batch in reader {
            batches.push(batch.map_err(|e| SweepError::data(path, e))?);
        }
    }
    let Some(schema) = schema else { return Ok(None) };
    let all = arrow_select::concat::concat_batches(&schema, &batches)
        .map_err(|e| SweepError::data(&parts[0], e))?;
    sort_by_index(&all).map(Some)
}

/// Writes `rows` to `path` through a name no other writer uses, then renames it into place.
pub(super) fn write_view(
    path: &Path,
    kv: Vec<parquet::file::metadata::KeyValue>,
    rows: &RecordBatch,
    row_group: usize,
) -> Result<(), SweepError> {
    let name = path.file_name().expect("a file name").to_string_lossy();
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let own = path.with_file_name(format!(".{name}.{}-{nonce}", std::process::id()));
    let mut w = PartWriter::create(&own, rows.schema(), kv, row_group)?;
    w.write(rows)?;
    w.finish_and_publish()?;
    crate::safe_io::publish(&own, path)
}

/// Writes the views ([`write_views`]) and the card that maps them (with none, the card of an
/// incomplete dataset); `own` is the caller's lock label, so others' live locks are told apart.
pub fn publish(
    dir: &DatasetDir,
    sweep: &Sweep,
    skip: &[PathBuf],
    own: &str,
) -> Result<Vec<View>, SweepError> {
    let others_live = dir.live_locks().iter().any(|(label, _)| label != own);
    let views = write_views(dir, sweep, skip, others_live)?;
    super::card::write_card(dir, sweep, &views)?;
    Ok(views)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stale views go; a file of the user's in a folder of the same name stays, with its folder.
    #[test]
    fn removing_views_removes_only_view_files() {
        let root = std::env::temp_dir().join(format!("gearsim-views-rm-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        for folder in ["split", "unit"] {
            fs::create_dir_all(root.join(folder)).unwrap();
            for side in HF_SIDES {
                fs::write(root.join(folder).join(format!("{side}.parquet")), b"x").unwrap();
            }
        }
        fs::write(root.join("unit").join("notes.txt"), b"mine").unwrap();
        remove_views(&root).unwrap();
        assert!(!root.join("split").exists(), "an emptied folder goes");
        assert!(!root.join("unit").join("train.parquet").exists());
        assert_eq!(fs::read(root.join("unit").join("notes.txt")).unwrap(), b"mine");
        fs::remove_dir_all(&root).unwrap();
    }
}
