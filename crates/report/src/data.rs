use std::path::{Path, PathBuf};

use messages::events::{Event, EventKind};
use rigidity::Vec3;
use rundir::metrics::{Estimate, InstantFigures, InstantInput, instant_figures};
use rundir::schema;
use scenario::Scenario;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{dir}: not a directory")]
    NotADirectory { dir: PathBuf },
    #[error(
        "{path}: missing (a run directory has config.toml, rigidity.csv, truth.csv, agents.csv, weights.csv, events.csv)"
    )]
    Missing { path: PathBuf },
    #[error("{path}: {reason}")]
    Malformed { path: PathBuf, reason: String },
    #[error("{path}: cannot draw: {reason}")]
    Plot { path: PathBuf, reason: String },
    #[error("{path}: cannot write: {reason}")]
    Write { path: PathBuf, reason: String },
}

/// The largest magnitude a run directory's number may have.
const MAX_MAGNITUDE: f64 = 1e15;

/// One CSV file: its header and its columns as numbers (an empty field is NaN).
#[derive(Debug, Clone)]
pub struct Table {
    pub path: PathBuf,
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// `unfinished`: the run ended without a summary (killed), so its last line may be
    /// cut short; it is dropped instead of refused.
    pub fn load(path: &Path, required: &[&str], unfinished: bool) -> Result<Self, ReportError> {
        Self::load_ordered(path, required, unfinished, true)
    }

    /// `strictly_increasing`: one row per instant (a wide table, which must have rows);
    /// otherwise rows of the same instant follow each other (a long table, which may
    /// have none: no pair was ever sensed).
    fn load_ordered(
        path: &Path,
        required: &[&str],
        unfinished: bool,
        strictly_increasing: bool,
    ) -> Result<Self, ReportError> {
        let malformed = |reason: String| ReportError::Malformed {
            path: path.to_owned(),
            reason,
        };
        let (mut reader, header) = open_csv(path, unfinished)?;
        if header.is_empty() || header == [""] {
            return Err(malformed("empty file (no header)".to_owned()));
        }
        for key in required {
            if !header.iter().any(|h| h == key) {
                return Err(malformed(format!("no column {key:?}")));
            }
        }
        let mut columns = vec![Vec::new(); header.len()];
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| malformed(format!("row {}: {e}", line + 2)))?;
            if record.len() != header.len() {
                return Err(malformed(format!(
                    "row {} has {} fields, the header {}",
                    line + 2,
                    record.len(),
                    header.len()
                )));
            }
            for ((column, field), name) in columns.iter_mut().zip(record.iter()).zip(&header) {
                let value: f64 = if field.is_empty() {
                    f64::NAN
                } else {
                    field.parse().map_err(|_| {
                        malformed(format!("row {}: {field:?} is not a number", line + 2))
                    })?
                };
                // NaN marks what a dead agent no longer reports; an infinity is never data
                // (and would hang the plots' axis ranges).
                if value.is_infinite() {
                    return Err(malformed(format!(
                        "row {}: {name} = {field:?} is not finite",
                        line + 2
                    )));
                }
                // No figure of a run comes near this (positions are within ±1e6 m); a
                // plot axis over ±1e308 overflows the plotting library.
                if value.abs() > MAX_MAGNITUDE {
                    return Err(malformed(format!(
                        "row {}: {name} = {field:?} is beyond ±{MAX_MAGNITUDE:e}",
                        line + 2
                    )));
                }
                column.push(value);
            }
        }
        if columns[0].is_empty() && strictly_increasing {
            return Err(malformed("no data rows".to_owned()));
        }
        let mut previous = f64::NEG_INFINITY;
        for (row, &t) in columns[0].iter().enumerate() {
            let in_order = if strictly_increasing {
                t > previous
            } else {
                t >= previous
            };
            if !(t >= 0.0 && in_order) {
                let after = if strictly_increasing {
                    "after"
                } else {
                    "not before"
                };
                return Err(malformed(format!(
                    "row {}: {} = {t} must be a time >= 0 {after} the previous row's {previous}",
                    row + 2,
                    header[0]
                )));
            }
            previous = t;
        }
        Ok(Self {
            path: path.to_owned(),
            header,
            columns,
        })
    }

    pub fn rows(&self) -> usize {
        self.columns[0].len()
    }

    pub fn col(&self, name: &str) -> Result<&[f64], ReportError> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|k| self.columns[k].as_slice())
            .ok_or_else(|| ReportError::Malformed {
                path: self.path.clone(),
                reason: format!("no column {name:?}"),
            })
    }

    pub fn time(&self) -> &[f64] {
        &self.columns[0]
    }

    /// Keeps the first `rows` rows.
    fn truncate(&mut self, rows: usize) {
        for column in &mut self.columns {
            column.truncate(rows);
        }
    }
}

/// `weights.csv` (long form): per logged instant, the sensed pairs and their weights.
#[derive(Debug, Clone)]
pub struct Weights {
    pub path: PathBuf,
    /// Per row: the instant, the pair `u < v` and its weight W_uv.
    pub time: Vec<f64>,
    pub pair: Vec<(usize, usize)>,
    pub weight: Vec<f64>,
    /// Per row: the row of `rigidity.csv` at the same instant.
    pub instant: Vec<usize>,
}

impl Weights {
    /// Reads `weights.csv`; every pair must be `u < v < n` and every instant one of
    /// `times` (rigidity.csv's).
    fn load(path: &Path, n: usize, unfinished: bool) -> Result<Self, ReportError> {
        let table = Table::load_ordered(path, &schema::WEIGHT_COLUMNS, unfinished, false)?;
        let malformed = |reason: String| ReportError::Malformed {
            path: path.to_owned(),
            reason,
        };
        let (u, v) = (table.col("u")?, table.col("v")?);
        let pair = u
            .iter()
            .zip(v)
            .enumerate()
            .map(|(row, (&u, &v))| {
                let id =
                    |x: f64| (x.fract() == 0.0 && x >= 0.0 && x < n as f64).then_some(x as usize);
                match (id(u), id(v)) {
                    (Some(a), Some(b)) if a < b => Ok((a, b)),
                    _ => Err(malformed(format!(
                        "row {}: pair ({u}, {v}) is not two robot ids u < v < {n}",
                        row + 2
                    ))),
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            path: path.to_owned(),
            weight: table.col("w")?.to_vec(),
            time: table.time().to_vec(),
            pair,
            instant: Vec::new(),
        })
    }

    /// Finds each row's instant among `times` (rigidity.csv's); a time that is not one of
    /// them is refused.
    fn align(&mut self, times: &[f64]) -> Result<(), ReportError> {
        let mut k = 0;
        self.instant = Vec::with_capacity(self.time.len());
        for (row, &t) in self.time.iter().enumerate() {
            // Both files are written at the same instants, in order: advance, never search.
            while k < times.len() && times[k] < t {
                k += 1;
            }
            if times.get(k) != Some(&t) {
                return Err(ReportError::Malformed {
                    path: self.path.clone(),
                    reason: format!(
                        "row {}: t_s = {t} is not an instant of rigidity.csv (truncated?)",
                        row + 2
                    ),
                });
            }
            self.instant.push(k);
        }
        Ok(())
    }

    fn last_time(&self) -> Option<f64> {
        self.time.last().copied()
    }

    /// Keeps the rows of instants before `end` (`inclusive`: and at it).
    fn truncate_at(&mut self, end: f64, inclusive: bool) {
        let keep = self
            .time
            .partition_point(|&t| if inclusive { t <= end } else { t < end });
        self.time.truncate(keep);
        self.pair.truncate(keep);
        self.weight.truncate(keep);
    }

    /// Every sensed pair's W_uv(t) on the `instants` rows of rigidity.csv (0 where it was
    /// out of range), pairs in the order `u < v`.
    pub fn series(&self, instants: usize) -> Vec<((usize, usize), Vec<f64>)> {
        let mut pairs: Vec<(usize, usize)> = self.pair.clone();
        pairs.sort_unstable();
        pairs.dedup();
        let mut series: Vec<Vec<f64>> = vec![vec![0.0; instants]; pairs.len()];
        for ((&k, pair), &w) in self.instant.iter().zip(&self.pair).zip(&self.weight) {
            let p = pairs.binary_search(pair).expect("every pair is listed");
            series[p][k] = w;
        }
        pairs.into_iter().zip(series).collect()
    }
}

/// Everything a run directory holds.
#[derive(Debug, Clone)]
pub struct RunData {
    pub scenario: Scenario,
    pub rigidity: Table,
    pub truth: Table,
    pub agents: Table,
    pub weights: Weights,
    /// `events.csv`, typed.
    pub events: Vec<Event>,
    /// `summary.json` as written live, when present.
    pub live_summary: Option<rundir::Summary>,
}

/// `meta.json`, when present, is a JSON object naming at least the scenario, the mode and
/// the config hash (what every writer of it writes).
fn check_meta(path: &Path) -> Result<(), ReportError> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let malformed = |reason: String| ReportError::Malformed {
        path: path.to_owned(),
        reason,
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| malformed(format!("not JSON: {e}")))?;
    let object = value
        .as_object()
        .ok_or_else(|| malformed(format!("expected a JSON object, found {value}")))?;
    for key in ["scenario", "mode", "config_hash"] {
        if !object.get(key).is_some_and(serde_json::Value::is_string) {
            return Err(malformed(format!("no string \"{key}\"")));
        }
    }
    Ok(())
}

impl RunData {
    pub fn load(dir: &Path) -> Result<Self, ReportError> {
        if !dir.is_dir() {
            return Err(ReportError::NotADirectory {
                dir: dir.to_owned(),
            });
        }
        let config_path = dir.join(schema::CONFIG_TOML);
        let text = std::fs::read_to_string(&config_path).map_err(|_| ReportError::Missing {
            path: config_path.clone(),
        })?;
        let scenario: Scenario = toml::from_str(&text).map_err(|e| ReportError::Malformed {
            path: config_path.clone(),
            reason: e.message().to_owned(),
        })?;
        let n = scenario.n();
        // Absent, the run was killed before its end; present, it must be whole: a summary
        // or meta.json that does not parse is refused by name, not taken for a kill.
        let summary_path = dir.join(schema::SUMMARY_JSON);
        let live_summary: Option<rundir::Summary> = match std::fs::read_to_string(&summary_path) {
            Err(_) => None,
            Ok(text) => Some(
                serde_json::from_str(&text).map_err(|e| ReportError::Malformed {
                    path: summary_path.clone(),
                    reason: format!("not a run summary: {e}"),
                })?,
            ),
        };
        check_meta(&dir.join(schema::META_JSON))?;
        // A run killed before its end (SIGKILL, power loss) wrote no summary; its files
        // were flushed about once a second, not all at the same instant.
        let unfinished = live_summary.is_none();
        let load = |name: &str, header: Vec<String>| {
            Table::load(
                &dir.join(name),
                &header.iter().map(String::as_str).collect::<Vec<_>>(),
                unfinished,
            )
        };
        let mut rigidity = load(schema::RIGIDITY_CSV, schema::rigidity_header(n))?;
        let mut truth = load(schema::TRUTH_CSV, schema::truth_header(n))?;
        let mut agents = load(schema::AGENTS_CSV, schema::agents_header(n))?;
        let mut weights = Weights::load(&dir.join(schema::WEIGHTS_CSV), n, unfinished)?;
        if unfinished {
            let mut rows = [&rigidity, &truth, &agents]
                .iter()
                .map(|t| t.rows())
                .min()
                .unwrap_or(0);
            let end = rows.checked_sub(1).map(|k| rigidity.time()[k]);
            match (end, weights.last_time()) {
                // The writer may have been killed amid the last instant's pairs: that
                // instant is dropped from every file.
                (Some(end), Some(last)) if last <= end => {
                    rows = rigidity.time().partition_point(|&t| t < last);
                    weights.truncate_at(last, false);
                }
                (Some(end), _) => weights.truncate_at(end, true),
                (None, _) => weights.truncate_at(f64::NEG_INFINITY, false),
            }
            if rows == 0 {
                return Err(ReportError::Malformed {
                    path: dir.to_owned(),
                    reason: "the run was killed before its first logged instant was complete"
                        .to_owned(),
                });
            }
            for table in [&mut rigidity, &mut truth, &mut agents] {
                table.truncate(rows);
            }
        }
        weights.align(rigidity.time())?;
        for table in [&truth, &agents] {
            if table.rows() != rigidity.rows() {
                return Err(ReportError::Malformed {
                    path: table.path.clone(),
                    reason: format!(
                        "{} rows, rigidity.csv has {} (truncated?)",
                        table.rows(),
                        rigidity.rows()
                    ),
                });
            }
        }
        let events = load_events(&dir.join(schema::EVENTS_CSV), unfinished)?;
        Ok(Self {
            scenario,
            rigidity,
            truth,
            agents,
            weights,
            events,
            live_summary,
        })
    }

    pub fn n(&self) -> usize {
        self.scenario.n()
    }

    /// The figures of every logged instant, with the recorder's formulas
    /// ([`instant_figures`]); also the λ7 and λ8 of each row.
    pub fn instants(&self) -> Result<Vec<(InstantInputOwned, InstantFigures)>, ReportError> {
        let n = self.n();
        let t = self.rigidity.time();
        let lambda7 = self.rigidity.col("lambda7")?;
        let lambda8 = self.rigidity.col("lambda8")?;
        fn vectors<'a>(
            table: &'a Table,
            n: usize,
            prefix: &str,
            names: [&str; 3],
        ) -> Result<Vec<[&'a [f64]; 3]>, ReportError> {
            (0..n)
                .map(|i| {
                    Ok([
                        table.col(&format!("{prefix}{i}_{}", names[0]))?,
                        table.col(&format!("{prefix}{i}_{}", names[1]))?,
                        table.col(&format!("{prefix}{i}_{}", names[2]))?,
                    ])
                })
                .collect()
        }
        let real = vectors(&self.truth, n, "robot", ["x_m", "y_m", "z_m"])?;
        let reference = vectors(&self.truth, n, "robot", ["ref_x_m", "ref_y_m", "ref_z_m"])?;
        let estimate = vectors(
            &self.agents,
            n,
            "agent",
            ["px_hat_m", "py_hat_m", "pz_hat_m"],
        )?;
        let hats: Vec<&[f64]> = (0..n)
            .map(|i| self.rigidity.col(&format!("lambda7_hat_{i}")))
            .collect::<Result<_, _>>()?;
        // Absent in run directories written before agents estimated λ8.
        let hats8: Vec<Option<&[f64]>> = (0..n)
            .map(|i| self.rigidity.col(&format!("lambda8_hat_{i}")).ok())
            .collect();
        // Absent in run directories written before agents certified λ̂7.
        let bounds: Vec<Option<&[f64]>> = (0..n)
            .map(|i| self.rigidity.col(&format!("lambda7_bound_{i}")).ok())
            .collect();
        let at = |c: &[&[f64]; 3], k: usize| Vec3::new(c[0][k], c[1][k], c[2][k]);
        let special = self.scenario.agents.special;
        Ok((0..t.len())
            .map(|k| {
                let live = rundir::metrics::live_team(&self.events, n, t[k]);
                let owned = InstantInputOwned {
                    time: t[k],
                    lambda7: lambda7[k],
                    lambda8: lambda8[k],
                    positions: real.iter().map(|c| at(c, k)).collect(),
                    references: reference.iter().map(|c| at(c, k)).collect(),
                    estimates: (0..n)
                        .map(|i| {
                            // NaN in the CSV: no joined estimate at that instant.
                            (live[i] && hats[i][k].is_finite()).then(|| Estimate {
                                position: at(&estimate[i], k),
                                lambda7_hat: hats[i][k],
                                lambda8_hat: hats8[i].map_or(f64::NAN, |h| h[k]),
                                lambda7_bound: bounds[i].map_or(f64::NAN, |b| b[k]),
                            })
                        })
                        .collect(),
                    live,
                };
                let figures =
                    instant_figures(&owned.input(special, self.scenario.potential.lambda_min));
                (owned, figures)
            })
            .collect())
    }
}

/// One row of the CSVs as [`InstantInput`] needs it, owned.
#[derive(Debug, Clone)]
pub struct InstantInputOwned {
    pub time: f64,
    pub lambda7: f64,
    pub lambda8: f64,
    pub positions: Vec<Vec3>,
    pub references: Vec<Vec3>,
    pub live: Vec<bool>,
    pub estimates: Vec<Option<Estimate>>,
}

impl InstantInputOwned {
    pub fn input(&self, special: usize, lambda_min: f64) -> InstantInput<'_> {
        InstantInput {
            time: self.time,
            lambda7: self.lambda7,
            lambda8: self.lambda8,
            positions: &self.positions,
            references: &self.references,
            live: &self.live,
            estimates: &self.estimates,
            special,
            lambda_min,
        }
    }
}

/// `events.csv`, every row typed; an unknown event or a bad field is refused.
fn load_events(path: &Path, unfinished: bool) -> Result<Vec<Event>, ReportError> {
    let malformed = |reason: String| ReportError::Malformed {
        path: path.to_owned(),
        reason,
    };
    let (mut reader, header) = open_csv(path, unfinished)?;
    if header != schema::EVENT_COLUMNS {
        return Err(malformed(format!(
            "header {header:?}, expected {:?}",
            schema::EVENT_COLUMNS
        )));
    }
    let mut events = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let r = record.map_err(|e| malformed(format!("row {}: {e}", line + 2)))?;
        let field = |k: usize| r.get(k).unwrap_or("");
        let time: f64 = field(0)
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| malformed(format!("row {}: bad time {:?}", line + 2, field(0))))?;
        let kind = EventKind::parse(field(1), field(2), field(3)).ok_or_else(|| {
            malformed(format!(
                "row {}: unknown event {:?} {:?} {:?}",
                line + 2,
                field(1),
                field(2),
                field(3)
            ))
        })?;
        events.push(Event {
            time,
            kind,
            detail: field(3).to_owned(),
        });
    }
    Ok(events)
}

/// A CSV file read into memory.
type CsvReader = csv::Reader<std::io::Cursor<Vec<u8>>>;

/// A CSV file of the run directory opened, with its header; a missing file or an
/// unreadable header is refused with the file's name. `unfinished`: a last line without
/// its newline (the writer was killed mid-line) is left out.
fn open_csv(path: &Path, unfinished: bool) -> Result<(CsvReader, Vec<String>), ReportError> {
    if !path.is_file() {
        return Err(ReportError::Missing {
            path: path.to_owned(),
        });
    }
    let mut bytes = std::fs::read(path).map_err(|e| ReportError::Malformed {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    if unfinished && bytes.last().is_some_and(|&b| b != b'\n') {
        // Keep the header even if it is the cut line: then the file has no rows.
        let cut = bytes.iter().rposition(|&b| b == b'\n');
        if let Some(end) = cut {
            bytes.truncate(end + 1);
        }
    }
    let malformed = |e: csv::Error| ReportError::Malformed {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    let mut reader = csv::Reader::from_reader(std::io::Cursor::new(bytes));
    let header = reader
        .headers()
        .map_err(malformed)?
        .iter()
        .map(str::to_owned)
        .collect();
    Ok((reader, header))
}
