//! One CSV file of the run directory, written row by row.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::RunDirError;

pub struct Table {
    path: PathBuf,
    writer: csv::Writer<BufWriter<File>>,
}

impl Table {
    pub fn create(dir: &Path, name: &str, header: &[String]) -> Result<Self, RunDirError> {
        let path = dir.join(name);
        let file = File::create(&path).map_err(RunDirError::io(&path))?;
        let mut table = Self {
            writer: csv::Writer::from_writer(BufWriter::with_capacity(1 << 20, file)),
            path,
        };
        table.row(header.iter().map(String::as_str))?;
        Ok(table)
    }

    fn csv_error(&self) -> impl Fn(csv::Error) -> RunDirError + '_ {
        |source| RunDirError::Csv {
            path: self.path.clone(),
            source,
        }
    }

    pub fn row<'a>(
        &mut self,
        fields: impl IntoIterator<Item = &'a str>,
    ) -> Result<(), RunDirError> {
        for field in fields {
            self.writer.write_field(field).map_err(self.csv_error())?;
        }
        self.writer
            .write_record(None::<&[u8]>)
            .map_err(self.csv_error())
    }

    /// A row of a time and numbers (NaN: an empty field), formatted with ryu: exact
    /// round trip, no allocation per field.
    pub fn numbers(&mut self, time: &str, values: &[f64]) -> Result<(), RunDirError> {
        self.writer.write_field(time).map_err(self.csv_error())?;
        let mut buffer = ryu::Buffer::new();
        for &v in values {
            let integral;
            let field = if !v.is_finite() {
                ""
            } else if v.fract() == 0.0 && v.abs() < 1e15 {
                // Counts (and whole numbers) as integers: "13", not "13.0".
                integral = (v as i64).to_string();
                &integral
            } else {
                buffer.format_finite(v)
            };
            self.writer.write_field(field).map_err(self.csv_error())?;
        }
        self.writer
            .write_record(None::<&[u8]>)
            .map_err(self.csv_error())
    }

    pub fn flush(&mut self) -> Result<(), RunDirError> {
        self.writer.flush().map_err(RunDirError::io(&self.path))
    }
}
