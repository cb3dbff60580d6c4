use std::path::{Path, PathBuf};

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
}

/// One CSV file: its header and its columns as numbers (an empty field is NaN).
#[derive(Debug, Clone)]
pub struct Table {
    pub path: PathBuf,
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    pub fn load(path: &Path, required: &[&str]) -> Result<Self, ReportError> {
        if !path.is_file() {
            return Err(ReportError::Missing {
                path: path.to_owned(),
            });
        }
        let malformed = |reason: String| ReportError::Malformed {
            path: path.to_owned(),
            reason,
        };
        let mut reader = csv::Reader::from_path(path).map_err(|e| malformed(e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| malformed(e.to_string()))?
            .iter()
            .map(str::to_owned)
            .collect();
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
            for (column, field) in columns.iter_mut().zip(record.iter()) {
                let value = if field.is_empty() {
                    f64::NAN
                } else {
                    field.parse().map_err(|_| {
                        malformed(format!("row {}: {field:?} is not a number", line + 2))
                    })?
                };
                column.push(value);
            }
        }
        if columns[0].is_empty() {
            return Err(malformed("no data rows".to_owned()));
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
}

/// Everything a run directory holds.
#[derive(Debug, Clone)]
pub struct RunData {
    pub scenario: Scenario,
    pub rigidity: Table,
    pub truth: Table,
    pub agents: Table,
    pub weights: Table,
    /// `events.csv` rows: time, event, detail.
    pub events: Vec<(f64, String, String)>,
    /// `summary.json` as written live, when present.
    pub live_summary: Option<sim::Summary>,
}

impl RunData {
    pub fn load(dir: &Path) -> Result<Self, ReportError> {
        if !dir.is_dir() {
            return Err(ReportError::NotADirectory {
                dir: dir.to_owned(),
            });
        }
        let config_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&config_path).map_err(|_| ReportError::Missing {
            path: config_path.clone(),
        })?;
        let scenario: Scenario = toml::from_str(&text).map_err(|e| ReportError::Malformed {
            path: config_path.clone(),
            reason: e.message().to_owned(),
        })?;
        let n = scenario.n();
        let per = |prefix: &str, names: &[&str]| -> Vec<String> {
            (0..n)
                .flat_map(|i| names.iter().map(move |q| format!("{prefix}{i}_{q}")))
                .collect()
        };
        let hats: Vec<String> = (0..n).map(|i| format!("lambda7_hat_{i}")).collect();
        let mut rigidity_keys: Vec<&str> = sim::RIGIDITY_COLUMNS.to_vec();
        rigidity_keys.extend(hats.iter().map(String::as_str));
        let truth_names = per("robot", &sim::TRUTH_QUANTITIES);
        let agent_names = per("agent", &sim::AGENT_QUANTITIES);
        let rigidity = Table::load(&dir.join("rigidity.csv"), &rigidity_keys)?;
        let truth = Table::load(
            &dir.join("truth.csv"),
            &truth_names.iter().map(String::as_str).collect::<Vec<_>>(),
        )?;
        let agents = Table::load(
            &dir.join("agents.csv"),
            &agent_names.iter().map(String::as_str).collect::<Vec<_>>(),
        )?;
        let weight_names: Vec<String> = (0..n)
            .flat_map(|u| (u + 1..n).map(move |v| (u, v)))
            .flat_map(|(u, v)| {
                sim::WEIGHT_QUANTITIES
                    .iter()
                    .map(move |q| format!("{q}_{u}_{v}"))
            })
            .collect();
        let weights = Table::load(
            &dir.join("weights.csv"),
            &weight_names.iter().map(String::as_str).collect::<Vec<_>>(),
        )?;
        for table in [&truth, &agents, &weights] {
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
        let events_path = dir.join("events.csv");
        if !events_path.is_file() {
            return Err(ReportError::Missing { path: events_path });
        }
        let malformed = |reason: String| ReportError::Malformed {
            path: events_path.clone(),
            reason,
        };
        let mut reader =
            csv::Reader::from_path(&events_path).map_err(|e| malformed(e.to_string()))?;
        let mut events = Vec::new();
        for record in reader.records() {
            let r = record.map_err(|e| malformed(e.to_string()))?;
            let time: f64 = r
                .get(0)
                .unwrap_or("")
                .parse()
                .map_err(|_| malformed(format!("bad time {:?}", r.get(0))))?;
            events.push((
                time,
                r.get(1).unwrap_or("").to_owned(),
                r.get(2).unwrap_or("").to_owned(),
            ));
        }
        let live_summary = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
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

    /// Agents that died during the run and when (from `agent crash` events).
    pub fn deaths(&self) -> Vec<(usize, f64)> {
        self.events
            .iter()
            .filter(|(_, e, _)| e == "agent crash")
            .filter_map(|(t, _, d)| {
                Some((
                    d.strip_prefix("agent ")?
                        .split_whitespace()
                        .next()?
                        .parse()
                        .ok()?,
                    *t,
                ))
            })
            .collect()
    }
}
