//! `report.html`: one self-contained page per run directory — the summary, every figure
//! (PNG embedded as a data URI), the events, the scenario and the meta — readable offline
//! in any browser, and easy to attach to a message.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use serde_json::Value;

use crate::plots::FIGURES;
use crate::{ReportError, RunData};
use rundir::schema;

/// The page's file name inside the run directory.
pub const REPORT_HTML: &str = "report.html";

/// The events listed on the page; a longer run says how many it left out (all of them are
/// in `events.csv`).
const MAX_EVENTS: usize = 300;

/// What each figure shows, under its picture.
fn caption(name: &str) -> &'static str {
    match name {
        "fig7_position_error" => {
            "Paper fig. 7: each agent's position-estimate error relative to the centroid, \
             ‖(p̂ᵢ − p̂c) − (pᵢ − pc)‖, with its mean after the warm-up (dashed)."
        }
        "fig8_lambda7" => {
            "Paper fig. 8: the true rigidity eigenvalue λ7, every agent's estimate λ̂7ᵢ and \
             λmin (dashed); below, the estimation error."
        }
        "fig9_weights" => "Paper fig. 9: the edge weights W_uv(t); 0 means the link is lost.",
        "fig10_edges" => "Paper fig. 10: the number of links with a non-zero weight.",
        "fig11_positions" => {
            "Paper fig. 11: each robot's true position and the operator references, per axis."
        }
        "fig12_tracking_error" => {
            "Paper fig. 12: the velocity-tracking error, mean over robots of ‖pᵢ − pᵢ,real‖ (eq. 36)."
        }
        "trajectories_top" => "Top view of every robot's path, with the obstacles in grey.",
        "lambda_gap" => {
            "The gap λ8 − λ7: where it is small, λ7 is nearly repeated and its gradient \
             unreliable."
        }
        _ => "",
    }
}

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A JSON value as a table cell: numbers with four significant figures, text as is,
/// lists and objects as compact JSON.
fn cell(value: &Value) -> String {
    match value {
        Value::Null => "—".to_owned(),
        Value::Bool(b) => b.to_string(),
        Value::String(s) => escape(s),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(x)) => number(x),
            _ => n.to_string(),
        },
        other => escape(&other.to_string()),
    }
}

fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if x.abs() >= 1e5 || x.abs() < 1e-3 {
        format!("{x:.3e}")
    } else {
        let decimals = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        let text = format!("{x:.decimals$}");
        // 7.500 reads as a rounded 7.5; the trailing zeros say nothing.
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            text
        }
    }
}

fn key_value_table(out: &mut String, object: &serde_json::Map<String, Value>) {
    out.push_str("<table class=\"kv\">\n");
    for (key, value) in object {
        let _ = writeln!(
            out,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(key),
            cell(value)
        );
    }
    out.push_str("</table>\n");
}

/// Reads a JSON object file of the run directory; `None` when it is missing or not an
/// object (the page says so instead of failing: a crashed run still gets its page).
fn json_object(path: &Path) -> Option<serde_json::Map<String, Value>> {
    let text = std::fs::read_to_string(path).ok()?;
    match serde_json::from_str(&text).ok()? {
        Value::Object(map) => Some(map),
        _ => None,
    }
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1400px;padding:0 1em;color:#222}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;font-size:0.9em}th,td{border:1px solid #ddd;padding:2px 8px;text-align:left}\
table.kv th{background:#f4f4f4;font-weight:normal;font-family:monospace}\
.verdict{padding:0.6em 1em;border-radius:4px;font-weight:bold}.sound{background:#e3f4e1}.unsound{background:#fbe0de}\
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:0.9em;color:#555}\
pre{background:#f7f7f7;padding:0.8em;overflow-x:auto;font-size:0.85em}nav a{margin-right:1em}";

/// Counts the figures the browser decoded into `data-figures-rendered` on `<body>` (and
/// marks one that failed), so that a headless browser's DOM dump says whether every figure
/// rendered.
const SCRIPT: &str = "window.addEventListener('load',function(){var imgs=document.querySelectorAll('figure img');\
var ok=0;imgs.forEach(function(i){if(i.complete&&i.naturalWidth>0){ok++;}else{i.insertAdjacentHTML('afterend',\
'<p class=\"verdict unsound\">this figure did not render</p>');}});\
document.body.setAttribute('data-figures-rendered',ok+'/'+imgs.length);});";

/// Writes `dir/report.html` from the run directory's files (the figures must have been
/// drawn) and `summary`, the figures the page shows. Returns the page's path.
pub fn write_html(
    dir: &Path,
    data: &RunData,
    summary: &rundir::Summary,
) -> Result<PathBuf, ReportError> {
    let s = &data.scenario;
    let meta = json_object(&dir.join(schema::META_JSON));
    let config = std::fs::read_to_string(dir.join(schema::CONFIG_TOML)).unwrap_or_default();
    let summary_value = match serde_json::to_value(summary) {
        Ok(Value::Object(map)) => map,
        _ => serde_json::Map::new(),
    };

    let mut out = String::new();
    let title = format!(
        "{} — seed {}, {} agents, {} estimator",
        s.name,
        s.seed,
        s.n(),
        s.estimator.mode.as_str()
    );
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{t}</title>\n<style>{STYLE}</style>\n<script>{SCRIPT}</script>\n</head>\n<body>\n\
         <h1>{t}</h1>\n",
        t = escape(&title)
    );
    out.push_str(
        "<nav><a href=\"#summary\">summary</a><a href=\"#figures\">figures</a>\
         <a href=\"#events\">events</a><a href=\"#scenario\">scenario</a><a href=\"#meta\">meta</a></nav>\n",
    );

    // The verdict first: what someone opening the page wants to know.
    verdict(&mut out, summary);

    out.push_str("<h2 id=\"summary\">Summary</h2>\n");
    let source = if data.live_summary.is_some() {
        "summary.json, written by the run"
    } else {
        "recomputed from the CSVs (the run left no summary.json)"
    };
    let _ = writeln!(out, "<p>From {source}.</p>");
    key_value_table(&mut out, &summary_value);

    figures(&mut out, dir)?;

    events(&mut out, &data.events);

    out.push_str("<h2 id=\"scenario\">Scenario</h2>\n<p>The resolved scenario every process ran on (<a href=\"config.toml\">config.toml</a>).</p>\n");
    let _ = writeln!(out, "<pre>{}</pre>", escape(&config));

    out.push_str("<h2 id=\"meta\">Meta</h2>\n");
    match meta {
        Some(map) => key_value_table(&mut out, &map),
        None => out.push_str("<p>No readable meta.json in this run directory.</p>\n"),
    }
    out.push_str("</body>\n</html>\n");

    let path = dir.join(REPORT_HTML);
    std::fs::write(&path, out).map_err(|e| ReportError::Write {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    Ok(path)
}

/// The page's first line: sound, or what failed.
fn verdict(out: &mut String, summary: &rundir::Summary) {
    match summary.failure_line() {
        Some(line) => {
            let _ = writeln!(
                out,
                "<p class=\"verdict unsound\">FAILED: {}</p>",
                escape(&line)
            );
        }
        None => {
            let _ = writeln!(
                out,
                "<p class=\"verdict sound\">{}: sound — λ7 min {} (λmin {}), {} collisions, \
                 e_λ rel mean {:.2} %</p>",
                escape(&summary.exit_reason),
                number(summary.lambda7_min),
                number(summary.lambda_min),
                summary.collisions,
                100.0 * summary.e_lambda_rel_mean
            );
        }
    }
}

/// Every figure, embedded, with its caption and links to its files.
fn figures(out: &mut String, dir: &Path) -> Result<(), ReportError> {
    out.push_str("<h2 id=\"figures\">Figures</h2>\n");
    for name in FIGURES {
        let png = dir.join(format!("{name}.png"));
        let bytes = std::fs::read(&png).map_err(|_| ReportError::Missing { path: png.clone() })?;
        let _ = writeln!(
            out,
            "<figure id=\"{name}\"><img alt=\"{name}\" src=\"data:image/png;base64,{}\">\
             <figcaption><b>{name}</b> (<a href=\"{name}.png\">png</a>, <a href=\"{name}.svg\">svg</a>): {}</figcaption></figure>",
            base64::engine::general_purpose::STANDARD.encode(&bytes),
            escape(caption(name))
        );
    }
    Ok(())
}

/// The run's events, the first [`MAX_EVENTS`] as a table.
fn events(out: &mut String, events: &[messages::events::Event]) {
    out.push_str("<h2 id=\"events\">Events</h2>\n");
    if events.is_empty() {
        out.push_str("<p>No events.</p>\n");
    } else {
        let _ = writeln!(
            out,
            "<p>{} events{} (all in <a href=\"events.csv\">events.csv</a>).</p>",
            events.len(),
            if events.len() > MAX_EVENTS {
                format!(", the first {MAX_EVENTS} listed")
            } else {
                String::new()
            }
        );
        out.push_str(
            "<table>\n<tr><th>t [s]</th><th>event</th><th>subject</th><th>detail</th></tr>\n",
        );
        for event in events.iter().take(MAX_EVENTS) {
            let _ = writeln!(
                out,
                "<tr><td>{:.3}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                event.time,
                escape(event.kind.name()),
                escape(&event.kind.subject()),
                escape(&event.detail)
            );
        }
        out.push_str("</table>\n");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_for_html() {
        assert_eq!(
            escape("<a href=\"x\">&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;&lt;/a&gt;"
        );
    }

    #[test]
    fn numbers_keep_four_significant_figures() {
        assert_eq!(number(9.407974), "9.408");
        assert_eq!(number(0.0017084), "0.001708");
        assert_eq!(number(14.64), "14.64");
        assert_eq!(number(1234.4), "1234");
        assert_eq!(number(3e13), "3.000e13");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(7.5), "7.5");
        assert_eq!(number(20.0), "20");
        assert_eq!(number(f64::NAN), "NaN");
    }
}
