//! Datasets in the milliSonic layout, real or simulated:
//!
//! ```text
//! DIR/sequenceN/heatmap/<name ending in a frame number>.npy   float [angle, range]
//! DIR/sequenceN/raw_data/radar_odometry.txt                  name t x y yaw_deg   (one line per frame)
//! DIR/dataset.json                                           (simulator only) roles, passes, offsets
//! ```
//!
//! Frames are matched between heatmaps and odometry by the number at the end of their names.
//! Without `dataset.json` (the real dataset) the map/query split falls back to the paper's.

pub mod npy;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use npy::{heatmap_from_npy_bytes, read_heatmap, write_npy_f32, write_npy_f32_iter, write_npy_f64};

/// What is wrong with a dataset.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// A file or directory could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file's content is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where in it.
        message: String,
    },
    /// The dataset lacks something asked for.
    #[error("{0}")]
    Missing(String),
}

pub use mmplace_core::Pose;

/// Why an odometry file (`name t x y yaw_deg` per line) cannot be read.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum OdometryError {
    /// A line with too few columns.
    #[error("line {line}: {columns} columns, expected name t x y yaw")]
    Columns {
        /// 1-based line.
        line: usize,
        /// Columns found.
        columns: usize,
    },
    /// A frame name with no number at its end.
    #[error("line {line}: frame name `{name}` does not end in a number")]
    FrameName {
        /// 1-based line.
        line: usize,
        /// The name as written.
        name: String,
    },
    /// A column that is not a finite number.
    #[error("line {line}: {column} `{text}` is not a finite number")]
    Number {
        /// 1-based line.
        line: usize,
        /// Which column (`x`, `y`, `yaw`).
        column: &'static str,
        /// The text found.
        text: String,
    },
    /// The same frame twice.
    #[error("line {line}: frame {frame} appears twice")]
    Duplicate {
        /// 1-based line.
        line: usize,
        /// The frame number.
        frame: usize,
    },
    /// Nothing but blank lines and comments.
    #[error("no odometry lines")]
    Empty,
}

/// One frame of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The frame number (from the file name).
    pub index: usize,
    /// The heatmap file.
    pub heatmap: PathBuf,
    /// Ground-truth pose.
    pub pose: Pose,
}

/// Per-frame facts the simulator records in `dataset.json` (absent for real data). The one
/// schema: the simulator writes it and the reader reads it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameFacts {
    /// Pass of each frame (0 = map pass).
    pub pass: Vec<usize>,
    /// Lateral offset from the map pass (m).
    pub lateral_offset_m: Vec<f64>,
    /// Heading offset from the map pass (degrees).
    pub rotation_offset_deg: Vec<f64>,
    /// Whether the turntable was sweeping.
    pub turntable_on: Vec<bool>,
    /// Turntable angle (degrees).
    #[serde(default)]
    pub turntable_deg: Vec<f64>,
    /// The radar's own pose per frame: x (m), y (m), heading (degrees). The odometry file holds
    /// the vehicle's.
    #[serde(default)]
    pub radar_pose: Vec<[f64; 3]>,
}

/// A sequence's description in the simulator's `dataset.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SequenceMeta {
    /// `sequenceN`.
    pub name: String,
    /// N.
    pub index: usize,
    /// `train` or `test`.
    pub role: String,
    /// `normal` or `hard`.
    #[serde(default)]
    pub difficulty: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The simulated area (`campus`, `city`, `parking`).
    #[serde(default)]
    pub area: String,
    /// `vehicle` or `turntable`.
    #[serde(default)]
    pub platform: String,
    /// Frame count.
    pub frames: usize,
    /// Half-open frame range of the map pass.
    #[serde(default)]
    pub map_frames: [usize; 2],
    /// Half-open frame range of the revisits (queries).
    #[serde(default)]
    pub query_frames: [usize; 2],
    /// The passes as the simulator planned them (perturbations of the route).
    #[serde(default)]
    pub passes: serde_json::Value,
    /// Seed of the world.
    #[serde(default)]
    pub world_seed: u64,
    /// Seed of the motion and the radar noise.
    #[serde(default)]
    pub seed: u64,
    /// Route length, m.
    #[serde(default)]
    pub route_m: f64,
    /// Whether `raw_data/adc_data.bin` was written.
    #[serde(default)]
    pub raw_data: bool,
    /// Per-frame facts.
    pub per_frame: FrameFacts,
}

/// The whole `dataset.json` the simulator writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Version of the generator, so a cache of an older one is not mistaken for this one.
    #[serde(default)]
    pub generator_version: String,
    /// `mini` or `standard`.
    #[serde(default)]
    pub preset: String,
    /// The benchmark seed.
    #[serde(default)]
    pub seed: u64,
    /// Seed of the simulated device's imperfections.
    #[serde(default)]
    pub device_seed: u64,
    /// The radar every sequence was recorded with.
    #[serde(default)]
    pub radar: Option<mmplace_core::RadarConfig>,
    /// The heatmap options of the `.npy` files.
    #[serde(default)]
    pub heatmap: Option<mmplace_core::HeatmapOptions>,
    /// The layout, in words.
    #[serde(default)]
    pub layout: String,
    /// One entry per sequence.
    pub sequences: Vec<SequenceMeta>,
}

/// What the dataset layout holds, in words (recorded in `dataset.json`).
pub const LAYOUT: &str = "sequenceN/heatmap/NNNNN.npy (float32 [angle, range], row 0 = +90° left), \
sequenceN/raw_data/radar_odometry.txt (name t x y yaw_deg), raw_data/adc_data.bin (DCA1000, with raw), \
raw_data/radar.cfg, raw_data/turntable.txt";

impl DatasetMeta {
    /// Pretty JSON, as written to `dataset.json` (an error, not an empty file, should a value
    /// not serialise).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

/// A sequence: its frames in order, and the simulator's facts when there are any.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// `sequenceN`.
    pub name: String,
    /// Its directory.
    pub dir: PathBuf,
    /// Frames sorted by number (only those with both a heatmap and a pose).
    pub frames: Vec<Frame>,
    /// Heatmaps that had no odometry line (skipped).
    pub unposed_heatmaps: usize,
    /// From `dataset.json`.
    pub meta: Option<SequenceMeta>,
}

/// Which frames play which part.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Map (database) frames, indices into `Sequence::frames`.
    pub database: Vec<usize>,
    /// Query frames (for training: training queries).
    pub queries: Vec<usize>,
    /// Validation queries (training sequences only).
    pub validation: Vec<usize>,
}

/// The official split sizes of the real training sequence (frames per part).
pub const OFFICIAL_TRAIN_PART: usize = 5800;

impl Sequence {
    /// Database / training-query / validation split of a training sequence: the simulator's
    /// passes 0, 1, 2 when known; otherwise the official 5800-frame parts when the sequence is
    /// long enough, else thirds.
    pub fn training_split(&self) -> Split {
        let n = self.frames.len();
        if let Some(passes) = self.passes() {
            let of = |p: usize| (0..n).filter(|&i| passes[i] == p).collect::<Vec<_>>();
            let rest: Vec<usize> = (0..n).filter(|&i| passes[i] >= 2).collect();
            return Split { database: of(0), queries: of(1), validation: rest };
        }
        let part = if n >= 3 * OFFICIAL_TRAIN_PART { OFFICIAL_TRAIN_PART } else { n / 3 };
        Split {
            database: (0..part).collect(),
            queries: (part..2 * part).collect(),
            validation: (2 * part..3 * part).collect(),
        }
    }

    /// Map / query split of a test sequence: the simulator's map pass vs the rest when known,
    /// otherwise the first `map_fraction` of the frames (the official sequence 1 split is
    /// 10500 of 19000 frames, 0.553).
    pub fn test_split(&self, map_fraction: f64) -> Split {
        let n = self.frames.len();
        if let Some(passes) = self.passes() {
            return Split {
                database: (0..n).filter(|&i| passes[i] == 0).collect(),
                queries: (0..n).filter(|&i| passes[i] != 0).collect(),
                validation: vec![],
            };
        }
        let cut = ((n as f64) * map_fraction.clamp(0.0, 1.0)).round() as usize;
        Split { database: (0..cut).collect(), queries: (cut..n).collect(), validation: vec![] }
    }

    /// Per-frame passes aligned with `frames`, when the simulator recorded them.
    pub fn passes(&self) -> Option<Vec<usize>> {
        self.per_frame(|f, i| f.pass.get(i).copied())
    }

    /// Per-frame (lateral m, rotation deg) offsets from the map pass, when recorded.
    pub fn offsets(&self) -> Option<Vec<(f64, f64)>> {
        self.per_frame(|f, i| Some((*f.lateral_offset_m.get(i)?, *f.rotation_offset_deg.get(i)?)))
    }

    /// Per-frame whether the turntable was sweeping, when the simulator recorded it.
    pub fn turntable_on(&self) -> Option<Vec<bool>> {
        self.per_frame(|f, i| f.turntable_on.get(i).copied())
    }

    /// Per-frame turntable angle (degrees, counter-clockwise), when recorded.
    pub fn turntable_deg(&self) -> Option<Vec<f64>> {
        self.per_frame(|f, i| f.turntable_deg.get(i).copied())
    }

    /// Per-frame heading of the radar itself (vehicle yaw + turntable, degrees), when recorded:
    /// the truth for the rotation between neighbouring frames.
    pub fn radar_heading_deg(&self) -> Option<Vec<f64>> {
        self.per_frame(|f, i| f.radar_pose.get(i).map(|p| p[2]))
    }

    fn per_frame<T>(&self, get: impl Fn(&FrameFacts, usize) -> Option<T>) -> Option<Vec<T>> {
        let facts = &self.meta.as_ref()?.per_frame;
        self.frames.iter().map(|f| get(facts, f.index)).collect()
    }
}

/// Left in a sequence directory by the simulator while it writes the sequence (and after a
/// crash): its frames are not all there, so the sequence is refused until it is regenerated.
pub const GENERATING_MARKER: &str = ".generating";
/// Written into a sequence directory by the simulator when the sequence is complete; its facts
/// (passes, offsets) are then in `dataset.json`, written when the whole run ends.
pub const COMPLETE_MARKER: &str = ".complete";

/// The sequences under `root` (`sequenceN` directories), by N.
pub fn list_sequences(root: &Path) -> Result<Vec<usize>, DatasetError> {
    let entries = std::fs::read_dir(root).map_err(|source| DatasetError::Io { path: root.into(), source })?;
    let mut out = Vec::new();
    for e in entries {
        let e = e.map_err(|source| DatasetError::Io { path: root.into(), source })?;
        let name = e.file_name();
        if let Some(n) = name.to_str().and_then(|s| s.strip_prefix("sequence")).and_then(|s| s.parse().ok())
            && e.path().join("heatmap").is_dir()
        {
            out.push(n);
        }
    }
    out.sort_unstable();
    Ok(out)
}

/// Open `root/sequenceN`.
pub fn open_sequence(root: &Path, index: usize) -> Result<Sequence, DatasetError> {
    let name = format!("sequence{index}");
    let dir = root.join(&name);
    let heatmap_dir = dir.join("heatmap");
    let odometry_path = dir.join("raw_data").join("radar_odometry.txt");
    if !heatmap_dir.is_dir() {
        return Err(DatasetError::Missing(format!("{} is not a directory", heatmap_dir.display())));
    }
    if dir.join(GENERATING_MARKER).exists() {
        return Err(DatasetError::Missing(format!(
            "{} is still being simulated, or its simulation stopped before the end ({} is there): \
             wait for `mmplace dataset` to finish, or run it again",
            dir.display(),
            GENERATING_MARKER
        )));
    }
    let text = std::fs::read_to_string(&odometry_path)
        .map_err(|source| DatasetError::Io { path: odometry_path.clone(), source })?;
    let poses = parse_odometry(&text)
        .map_err(|e| DatasetError::Format { path: odometry_path.clone(), message: e.to_string() })?;

    let heatmaps = numbered_heatmaps(&heatmap_dir)?;
    let mut unposed = 0;
    let mut frames = Vec::with_capacity(heatmaps.len());
    for (index, heatmap) in heatmaps {
        match poses.get(&index) {
            Some(&pose) => frames.push(Frame { index, heatmap, pose }),
            None => unposed += 1,
        }
    }
    if frames.is_empty() {
        return Err(DatasetError::Format {
            path: odometry_path,
            message: "no odometry line matches a heatmap's frame number".into(),
        });
    }
    let meta = read_meta(root)?.and_then(|all| all.into_iter().find(|m| m.index == index));
    // A simulated sequence without its facts would silently fall back to the real data's split.
    if meta.is_none() && dir.join(COMPLETE_MARKER).exists() {
        return Err(DatasetError::Missing(format!(
            "{} was simulated, but {} does not describe it: the `mmplace dataset` run that made it has \
             not finished (or dataset.json was removed); run it again with the same arguments",
            dir.display(),
            root.join("dataset.json").display()
        )));
    }
    Ok(Sequence { name, dir, frames, unposed_heatmaps: unposed, meta })
}

/// The `.npy` files of `dir` by the frame number at the end of their names (refused: two files
/// with one number, or none at all).
pub fn numbered_heatmaps(dir: &Path) -> Result<BTreeMap<usize, PathBuf>, DatasetError> {
    let mut heatmaps = BTreeMap::new();
    let entries = std::fs::read_dir(dir).map_err(|source| DatasetError::Io { path: dir.to_path_buf(), source })?;
    for e in entries {
        let e = e.map_err(|source| DatasetError::Io { path: dir.to_path_buf(), source })?;
        let path = e.path();
        if path.extension().is_some_and(|x| x == "npy")
            && let Some(n) = path.file_stem().and_then(|s| s.to_str()).and_then(trailing_number)
            && heatmaps.insert(n, path.clone()).is_some()
        {
            return Err(DatasetError::Format {
                path: dir.to_path_buf(),
                message: format!("two heatmaps carry frame number {n}"),
            });
        }
    }
    if heatmaps.is_empty() {
        return Err(DatasetError::Missing(format!("no numbered .npy heatmaps in {}", dir.display())));
    }
    Ok(heatmaps)
}

/// The sequences to evaluate when none are named: the `test` ones of `dataset.json`, or every
/// sequence but 0 (the training sequence of the real dataset).
pub fn test_sequences(root: &Path) -> Result<Vec<usize>, DatasetError> {
    let all = list_sequences(root)?;
    let meta = read_meta(root)?;
    Ok(all
        .into_iter()
        .filter(|&n| match &meta {
            Some(m) => m.iter().any(|s| s.index == n && s.role == "test"),
            None => n != 0,
        })
        .collect())
}

/// The simulator's per-sequence descriptions, if `root/dataset.json` exists.
pub fn read_meta(root: &Path) -> Result<Option<Vec<SequenceMeta>>, DatasetError> {
    let path = root.join("dataset.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(DatasetError::Io { path, source }),
    };
    let doc: DatasetMeta =
        serde_json::from_str(&text).map_err(|e| DatasetError::Format { path: path.clone(), message: e.to_string() })?;
    Ok(Some(doc.sequences))
}

/// Frame number → pose from `radar_odometry.txt` (name t x y yaw_deg; blank lines and `#`
/// comments ignored). Errors name the line.
pub fn parse_odometry(text: &str) -> Result<BTreeMap<usize, Pose>, OdometryError> {
    let mut out = BTreeMap::new();
    for (k, line) in text.lines().enumerate() {
        let line_no = k + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
        if cols.len() < 5 {
            return Err(OdometryError::Columns { line: line_no, columns: cols.len() });
        }
        let name = cols[0].trim_end_matches(".npy");
        let index = trailing_number(name)
            .ok_or_else(|| OdometryError::FrameName { line: line_no, name: cols[0].to_string() })?;
        let num = |c: usize, column: &'static str| -> Result<f64, OdometryError> {
            match cols[c].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(OdometryError::Number { line: line_no, column, text: cols[c].to_string() }),
            }
        };
        let pose = Pose::new(num(2, "x")?, num(3, "y")?, num(4, "yaw")?);
        if out.insert(index, pose).is_some() {
            return Err(OdometryError::Duplicate { line: line_no, frame: index });
        }
    }
    if out.is_empty() {
        return Err(OdometryError::Empty);
    }
    Ok(out)
}

/// One odometry line as the simulator writes it (`name t x y yaw_deg`, the frame number as a
/// five-digit name), which [`parse_odometry`] reads back.
pub fn odometry_line(frame: usize, time_s: f64, pose: &Pose) -> String {
    format!("{frame:05} {time_s:.6} {:.6} {:.6} {:.6}", pose.x_m, pose.y_m, pose.yaw_deg)
}

/// The run of decimal digits at the end of `s` (how frames are numbered in file names).
pub fn trailing_number(s: &str) -> Option<usize> {
    let digits = s.len() - s.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    if digits == 0 { None } else { s[s.len() - digits..].parse().ok() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_lines_are_parsed_and_errors_name_the_line() {
        let text = "00000 0.0 1.5 -2.0 90.0\n\n# comment\nframe_00007 0.7 3 4 -10\n";
        let poses = parse_odometry(text).unwrap();
        assert_eq!(poses.len(), 2);
        assert_eq!(poses[&0], Pose::new(1.5, -2.0, 90.0));
        assert_eq!(poses[&7], Pose::new(3.0, 4.0, -10.0));
        let e = |text: &str| parse_odometry(text).unwrap_err();
        assert_eq!(e("00000 0 1 2\n"), OdometryError::Columns { line: 1, columns: 4 });
        assert_eq!(e("00000 0 1 2\n").to_string(), "line 1: 4 columns, expected name t x y yaw");
        assert_eq!(e("00000 0 1 2 3\nx 0 1 2 3"), OdometryError::FrameName { line: 2, name: "x".into() });
        assert_eq!(e("00000 0 1 nan 3"), OdometryError::Number { line: 1, column: "y", text: "nan".into() });
        assert_eq!(e("00001 0 1 2 3\n1 0 1 2 3"), OdometryError::Duplicate { line: 2, frame: 1 });
        assert_eq!(e("# nothing\n"), OdometryError::Empty);
        // What the simulator writes reads back.
        let pose = Pose::new(-3.25, 7.5, 181.0);
        assert_eq!(parse_odometry(&odometry_line(42, 4.2, &pose)).unwrap()[&42], pose);
    }

    #[test]
    fn trailing_numbers() {
        assert_eq!(trailing_number("1656579345_00042"), Some(42));
        assert_eq!(trailing_number("00000"), Some(0));
        assert_eq!(trailing_number("abc"), None);
    }
}

#[cfg(test)]
mod layout_tests {
    use super::*;

    /// A real-dataset-like sequence: names with a prefix, no dataset.json, one heatmap without
    /// a pose.
    #[test]
    fn real_layout_without_metadata_splits_in_thirds_and_matches_by_number() {
        let root = tempfile::tempdir().unwrap();
        let seq = root.path().join("sequence0");
        std::fs::create_dir_all(seq.join("heatmap")).unwrap();
        std::fs::create_dir_all(seq.join("raw_data")).unwrap();
        let mut odometry = String::new();
        for i in 0..9 {
            std::fs::write(seq.join("heatmap").join(format!("1656_{i:05}.npy")), b"x").unwrap();
            odometry.push_str(&format!("1656_{i:05} {}.5 {i} {} 0\n", i, 2 * i));
        }
        std::fs::write(seq.join("heatmap").join("1656_00042.npy"), b"x").unwrap();
        std::fs::write(seq.join("raw_data").join("radar_odometry.txt"), odometry).unwrap();
        let s = open_sequence(root.path(), 0).unwrap();
        assert_eq!(s.frames.len(), 9);
        assert_eq!(s.unposed_heatmaps, 1);
        assert_eq!(s.frames[4].pose, Pose::new(4.0, 8.0, 0.0));
        assert!(s.frames[4].heatmap.ends_with("1656_00004.npy"));
        assert!(s.meta.is_none() && s.passes().is_none());
        let split = s.training_split();
        assert_eq!((split.database, split.queries, split.validation), (vec![0, 1, 2], vec![3, 4, 5], vec![6, 7, 8]));
        let test = s.test_split(10500.0 / 19000.0);
        assert_eq!(test.database.len(), 5);
        assert_eq!(test.queries, vec![5, 6, 7, 8]);
        assert_eq!(list_sequences(root.path()).unwrap(), vec![0]);

        // The same sequence as the simulator leaves it while writing it: refused.
        std::fs::write(seq.join(GENERATING_MARKER), b"").unwrap();
        let err = open_sequence(root.path(), 0).unwrap_err().to_string();
        assert!(err.contains("still being simulated") && err.contains("sequence0"), "{err}");
        // Finished, but the run's dataset.json not written yet: refused, not split in thirds.
        std::fs::remove_file(seq.join(GENERATING_MARKER)).unwrap();
        std::fs::write(seq.join(COMPLETE_MARKER), b"marker").unwrap();
        let err = open_sequence(root.path(), 0).unwrap_err().to_string();
        assert!(err.contains("does not describe it") && err.contains("dataset.json"), "{err}");
    }
}
