//! The formats graders' tools read, rendered from `POST /grade`'s verdicts: Gradescope's
//! `results.json`, JUnit XML (for CI-based graders) and CSV.
//!
//! Every text a client sent (submission ids) and every message is escaped for its format;
//! CSV cells that a spreadsheet would run as a formula are quoted as text.

use serde::Serialize;

use super::dto::grade::{GradeItem, GradeKind, GradeResponse, Verdict};

/// The output formats of `POST /grade`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradeFormat {
    Json,
    Gradescope,
    Junit,
    Csv,
}

impl GradeFormat {
    /// The format a request names (`"format"`), or its `Accept` header asks for.
    pub fn choose(requested: Option<&str>, accept: Option<&str>) -> Result<GradeFormat, String> {
        if let Some(name) = requested {
            return match name.to_ascii_lowercase().as_str() {
                "json" => Ok(GradeFormat::Json),
                "gradescope" => Ok(GradeFormat::Gradescope),
                "junit" | "xml" => Ok(GradeFormat::Junit),
                "csv" => Ok(GradeFormat::Csv),
                _ => Err(format!(
                    "unknown format \"{}\"; expected \"json\", \"gradescope\", \"junit\" or \"csv\"",
                    crate::model::clip(name, 40)
                )),
            };
        }
        // The known media type with the highest q (the first on ties); JSON by default.
        let accept = accept.unwrap_or("").to_ascii_lowercase();
        let mut best = (GradeFormat::Json, -1.0f64);
        for part in accept.split(',') {
            let mut pieces = part.split(';');
            let media = pieces.next().unwrap_or("").trim();
            let q = pieces
                .filter_map(|p| p.trim().strip_prefix("q=").and_then(|v| v.parse::<f64>().ok()))
                .next()
                .unwrap_or(1.0);
            let format = match media {
                "application/json" => GradeFormat::Json,
                "text/csv" => GradeFormat::Csv,
                "application/xml" | "text/xml" => GradeFormat::Junit,
                _ => continue,
            };
            if q > best.1 {
                best = (format, q);
            }
        }
        Ok(best.0)
    }

    /// The media type of the rendered answer.
    pub fn content_type(self) -> &'static str {
        match self {
            GradeFormat::Json | GradeFormat::Gradescope => "application/json",
            GradeFormat::Junit => "application/xml; charset=utf-8",
            GradeFormat::Csv => "text/csv; charset=utf-8",
        }
    }
}

/// One graded item, whatever its outcome.
struct Line {
    name: String,
    pass: bool,
    /// 0 to 1.
    score: f64,
    /// Plain words.
    output: String,
    /// A problem (the submission could not be graded) rather than a failed answer.
    error: bool,
}

/// A verdict in plain words.
fn summary(kind: GradeKind, v: &Verdict) -> String {
    let mut words = vec![if v.pass { "pass".to_string() } else { "fail".to_string() }];
    match kind {
        GradeKind::Fk => {
            if let (Some(p), Some(r)) = (v.position_error_m, v.rotation_error_rad) {
                words.push(format!("position error {p:.3e} m, rotation error {r:.3e} rad"));
            }
        }
        GradeKind::Ik => {
            if let Some(rows) = &v.rows {
                let invalid: Vec<String> = (0..rows.len())
                    .filter(|&i| !rows[i].valid)
                    .map(|i| i.to_string())
                    .collect();
                if !invalid.is_empty() {
                    let which = if invalid.len() == 1 { "row" } else { "rows" };
                    words.push(format!(
                        "{which} {} (from 0) do not reach the target",
                        invalid.join(", ")
                    ));
                }
            }
            if let Some(missing) = v.missing.as_ref().filter(|m| !m.is_empty()) {
                words.push(format!("{} reference solution(s) missing", missing.len()));
            }
            if let Some(duplicates) = v.duplicates.as_ref().filter(|d| !d.is_empty()) {
                words.push(format!("{} duplicate row(s)", duplicates.len()));
            }
            if let Some(score) = v.score {
                words.push(format!("score {score:.3}"));
            }
        }
        GradeKind::Id | GradeKind::Gravity | GradeKind::MassMatrix => {
            if let Some(max) = v.max_error {
                words.push(format!("largest error {max:.3e}"));
            }
            if let Some(wrong) = v.wrong.as_ref().filter(|w| !w.is_empty()) {
                words.push(format!("wrong: {}", wrong.join(", ")));
            }
        }
    }
    words.extend(v.findings.iter().cloned());
    words.join("; ")
}

fn lines(response: &GradeResponse) -> Vec<Line> {
    let kind = response.kind;
    let line = |index: usize, v: &Verdict| Line {
        name: v.id.clone().unwrap_or_else(|| format!("submission {index}")),
        pass: v.pass,
        score: v.score.unwrap_or(if v.pass { 1.0 } else { 0.0 }),
        output: summary(kind, v),
        error: false,
    };
    match (&response.verdict, &response.results) {
        (Some(v), _) => vec![line(0, v)],
        (None, Some(results)) => results
            .iter()
            .enumerate()
            .map(|(index, item)| match item {
                GradeItem::Verdict(v) => line(index, v),
                GradeItem::Error { id, error } => Line {
                    name: id.clone().unwrap_or_else(|| format!("submission {index}")),
                    pass: false,
                    score: 0.0,
                    output: format!("not graded: {}", error.error.detail),
                    error: true,
                },
            })
            .collect(),
        (None, None) => Vec::new(),
    }
}

#[derive(Serialize)]
struct GradescopeTest {
    name: String,
    score: f64,
    max_score: f64,
    output: String,
    visibility: &'static str,
}

#[derive(Serialize)]
struct GradescopeResults {
    score: f64,
    tests: Vec<GradescopeTest>,
}

/// Gradescope's `results.json`: one test per submission, each worth 1 point.
fn gradescope(response: &GradeResponse) -> String {
    let tests: Vec<GradescopeTest> = lines(response)
        .into_iter()
        .map(|l| GradescopeTest {
            name: format!("{} ({})", l.name, response.kind.as_str()),
            score: l.score,
            max_score: 1.0,
            output: l.output,
            visibility: "visible",
        })
        .collect();
    let results = GradescopeResults {
        score: tests.iter().map(|t| t.score).sum(),
        tests,
    };
    serde_json::to_string(&results).unwrap_or_default()
}

/// Text for XML content and attributes.
fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // As character references, so that parsers keep them in attributes.
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            // XML 1.0 allows no other control characters, nor U+FFFE and U+FFFF.
            c if (c as u32) < 0x20 || matches!(c, '\u{FFFE}' | '\u{FFFF}') => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// JUnit XML: one test case per submission; a failed answer is a `<failure>`, a submission
/// that could not be graded an `<error>`.
fn junit(response: &GradeResponse) -> String {
    let lines = lines(response);
    let failures = lines.iter().filter(|l| !l.pass && !l.error).count();
    let errors = lines.iter().filter(|l| l.error).count();
    let kind = response.kind.as_str();
    let mut xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"urdfkin grade {kind} {}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\">\n",
        xml_escape(&response.robot),
        lines.len()
    );
    for l in &lines {
        let name = xml_escape(&l.name);
        let output = xml_escape(&l.output);
        match (l.pass, l.error) {
            (true, _) => xml.push_str(&format!("    <testcase classname=\"{kind}\" name=\"{name}\"/>\n")),
            (false, false) => xml.push_str(&format!(
                "    <testcase classname=\"{kind}\" name=\"{name}\">\n      <failure message=\"{output}\">{output}</failure>\n    </testcase>\n"
            )),
            (false, true) => xml.push_str(&format!(
                "    <testcase classname=\"{kind}\" name=\"{name}\">\n      <error message=\"{output}\">{output}</error>\n    </testcase>\n"
            )),
        }
    }
    xml.push_str("  </testsuite>\n</testsuites>\n");
    xml
}

/// A CSV cell: quoted, quotes doubled, and a leading `=`, `+`, `-`, `@` (a formula to a
/// spreadsheet) made text.
fn csv_cell(text: &str) -> String {
    let text = if text.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{text}")
    } else {
        text.to_string()
    };
    format!("\"{}\"", text.replace('"', "\"\""))
}

/// CSV: a header, then one line per submission.
fn csv(response: &GradeResponse) -> String {
    let mut out = String::from("id,kind,pass,score,detail\n");
    for l in lines(response) {
        out.push_str(&format!(
            "{},{},{},{},{}\n",
            csv_cell(&l.name),
            response.kind.as_str(),
            l.pass,
            l.score,
            csv_cell(&l.output)
        ));
    }
    out
}

/// A plain-text table, one line per submission (for the command line).
pub fn table(response: &GradeResponse) -> String {
    let lines = lines(response);
    let width = lines.iter().map(|l| l.name.chars().count()).max().unwrap_or(2).max(2);
    let mut out = format!(
        "{} {} on {} ({} → {}), tolerance {} m, {} rad, {} + {} relative; urdfkin {}\n",
        lines.len(),
        response.kind.as_str(),
        response.robot,
        response.base,
        response.tip,
        response.tolerance.position_m,
        response.tolerance.rotation_rad,
        response.tolerance.torque,
        response.tolerance.relative,
        response.service_version
    );
    for l in &lines {
        let name: String = l.name.chars().filter(|c| !c.is_control()).collect();
        out.push_str(&format!("{name:<width$}  {:5.3}  {}\n", l.score, l.output));
    }
    let passed = lines.iter().filter(|l| l.pass).count();
    out.push_str(&format!("{passed} of {} pass\n", lines.len()));
    out
}

/// Verdicts below which a batch's JSON is written on one thread.
const VERDICTS_PER_THREAD: usize = 256;

/// The answer as JSON, a batch's verdicts written on up to `threads` threads (10,000 IK
/// verdicts are about 15 MB); the same bytes as [`render`] gives.
pub fn json(mut response: GradeResponse, threads: usize) -> Vec<u8> {
    let Some(results) = response.results.take() else {
        return render(&response, GradeFormat::Json).into_bytes();
    };
    let threads = crate::api::batch::threads_for(threads, results.len(), VERDICTS_PER_THREAD);
    // Serialising plain data (strings, numbers, vectors) cannot fail.
    let write = |items: &[GradeItem]| -> Vec<u8> {
        let mut out = Vec::with_capacity(items.len() * 1600);
        for (i, item) in items.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            let _ = serde_json::to_writer(&mut out, item);
        }
        out
    };
    let parts: Vec<Vec<u8>> = if threads == 1 {
        vec![write(&results)]
    } else {
        let size = results.len().div_ceil(threads);
        std::thread::scope(|scope| {
            let handles: Vec<_> = results.chunks(size).map(|c| scope.spawn(move || write(c))).collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
                .collect()
        })
    };
    // The answer without `results` is an object; `results` goes in as its last member.
    let mut out = serde_json::to_vec(&response).unwrap_or_default();
    if out.pop() != Some(b'}') {
        response.results = Some(results);
        return render(&response, GradeFormat::Json).into_bytes();
    }
    out.reserve(parts.iter().map(Vec::len).sum::<usize>() + parts.len() + 16);
    out.extend_from_slice(if out.len() > 1 {
        b",\"results\":["
    } else {
        b"\"results\":["
    });
    for (i, part) in parts.iter().filter(|p| !p.is_empty()).enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(part);
    }
    out.extend_from_slice(b"]}");
    out
}

/// The answer rendered in `format` (not [`GradeFormat::Json`], which is the response itself).
pub fn render(response: &GradeResponse, format: GradeFormat) -> String {
    match format {
        GradeFormat::Json => serde_json::to_string(response).unwrap_or_default(),
        GradeFormat::Gradescope => gradescope(response),
        GradeFormat::Junit => junit(response),
        GradeFormat::Csv => csv(response),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_text_is_escaped_in_every_format() {
        assert_eq!(
            xml_escape("<a href='x'>&\"\u{1}"),
            "&lt;a href=&apos;x&apos;&gt;&amp;&quot;\u{FFFD}"
        );
        assert_eq!(xml_escape("\u{FFFE}\u{FFFF}"), "\u{FFFD}\u{FFFD}");
        assert_eq!(csv_cell("=HYPERLINK(\"x\")"), "\"'=HYPERLINK(\"\"x\"\")\"");
        assert_eq!(csv_cell("plain, with comma"), "\"plain, with comma\"");
    }

    #[test]
    fn json_written_on_threads_is_the_same_bytes() {
        use crate::api::dto::batch::ItemError;
        use crate::api::dto::grade::ToleranceUsed;
        use crate::api::error::ApiError;
        let response = |n: usize| GradeResponse {
            kind: GradeKind::Ik,
            robot: "cobot".into(),
            base: "base_link".into(),
            tip: "tool0".into(),
            joints: vec!["j\"1".into()].into(),
            angle_unit: Default::default(),
            tolerance: ToleranceUsed {
                position_m: 1e-3,
                rotation_rad: 1e-3,
                torque: 1e-3,
                relative: 1e-3,
            },
            family: None,
            service_version: "0",
            verdict: None,
            results: Some(
                (0..n)
                    .map(|i| match i % 3 {
                        0 => GradeItem::Error {
                            id: Some(format!("<{i}>")),
                            error: ItemError {
                                index: i,
                                error: ApiError::invalid("submitted", "bad").problem(),
                            },
                        },
                        _ => GradeItem::Verdict(Verdict {
                            id: Some(format!("s{i}")),
                            pass: i % 2 == 0,
                            score: Some(i as f64 / 7.0),
                            ..Verdict::default()
                        }),
                    })
                    .collect(),
            ),
        };
        for n in [0, 1, 255, 256, 257, 1000] {
            let expected = render(&response(n), GradeFormat::Json);
            for threads in [1, 2, 3, 8] {
                assert_eq!(
                    String::from_utf8(json(response(n), threads)).unwrap(),
                    expected,
                    "{n} on {threads}"
                );
            }
        }
        let mut single = response(0);
        single.results = None;
        single.verdict = Some(Verdict::default());
        assert_eq!(json(single.clone(), 2), render(&single, GradeFormat::Json).into_bytes());
    }

    #[test]
    fn formats_are_chosen_by_name_or_accept_header() {
        assert_eq!(GradeFormat::choose(Some("JUnit"), None), Ok(GradeFormat::Junit));
        assert_eq!(GradeFormat::choose(None, Some("text/csv")), Ok(GradeFormat::Csv));
        assert_eq!(GradeFormat::choose(None, Some("*/*")), Ok(GradeFormat::Json));
        assert_eq!(
            GradeFormat::choose(None, Some("application/json, text/csv;q=0.1")),
            Ok(GradeFormat::Json)
        );
        assert_eq!(
            GradeFormat::choose(None, Some("text/csv;q=0.9, application/xml;q=0.95")),
            Ok(GradeFormat::Junit)
        );
        assert_eq!(xml_escape("a\nb\tc\r"), "a&#10;b&#9;c&#13;");
        assert!(GradeFormat::choose(Some("pdf"), None).is_err());
    }
}
