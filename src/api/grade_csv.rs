//! Submissions from a CSV file (a spreadsheet or a quiz export), for `urdfkin grade`: one
//! submission per row, turned into the JSON body `POST /grade` reads so that every check and
//! message is the endpoint's.
//!
//! The header names the fields: `id`, `q`, `qd`, `qdd`, `target`, `submitted` (and `kind`,
//! `base`, `tip`, `angle_unit`, the same on every row, for the whole file). A cell holds a
//! JSON value (`[[0.1, 0.2], …]`, `1.5`), a MATLAB matrix as `mat2str` writes it
//! (`[0.1 0.2;0.3 0.4]`), or text; `id` is always text, so `00042` stays `00042`. An empty cell
//! leaves its field out. A row without an `id` is named `row N`, N its line in the file.

use serde_json::{Map, Value};

/// Columns that describe the whole file rather than one submission.
const FILE_COLUMNS: [&str; 4] = ["kind", "base", "tip", "angle_unit"];

/// The `POST /grade` body for the CSV `text`; `settings` are the top-level fields given
/// otherwise (the command line's flags), which the file's own columns must agree with.
pub fn request_body(text: &[u8], mut settings: Map<String, Value>) -> Result<Value, String> {
    let text = text.strip_prefix("\u{feff}".as_bytes()).unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(text);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| format!("the header row: {e}"))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    if header.iter().all(|h| h.is_empty()) {
        return Err("the header row is empty: name the columns (id, q, target, submitted, …)".into());
    }
    for (i, name) in header.iter().enumerate() {
        if header[..i].contains(name) {
            return Err(format!("the column \"{}\" appears twice in the header", clip(name)));
        }
    }
    let mut submissions = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| match e.position() {
            Some(p) => format!("line {}: {e}", p.line()),
            None => e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let mut submission = Map::new();
        for (name, cell) in header.iter().zip(record.iter()) {
            if cell.is_empty() {
                continue;
            }
            if FILE_COLUMNS.contains(&name.as_str()) {
                let value = Value::String(cell.to_string());
                match settings.get(name) {
                    Some(given) if *given != value => {
                        return Err(format!(
                            "line {line}: \"{}\" is {}, but {} elsewhere: one file grades one {}",
                            clip(name),
                            clip(cell),
                            given,
                            if name == "kind" { "kind" } else { "chain" }
                        ))
                    }
                    _ => {
                        settings.insert(name.clone(), value);
                    }
                }
                continue;
            }
            let value = if name == "id" {
                Value::String(cell.to_string())
            } else {
                cell_value(cell)
            };
            submission.insert(name.clone(), value);
        }
        if submission.is_empty() {
            continue;
        }
        submission
            .entry("id")
            .or_insert_with(|| Value::String(format!("row {line}")));
        submissions.push(Value::Object(submission));
    }
    if submissions.is_empty() {
        return Err("no submissions: the file has a header but no rows".into());
    }
    if !settings.contains_key("kind") {
        return Err(
            "which kind of answer is graded? Give --kind (fk, ik, id, gravity, mass_matrix) or a kind column".into(),
        );
    }
    settings.insert("submissions".into(), Value::Array(submissions));
    Ok(Value::Object(settings))
}

/// A cell's value: JSON when it reads as JSON, a MATLAB matrix as nested arrays, else text.
fn cell_value(cell: &str) -> Value {
    if let Ok(value) = serde_json::from_str::<Value>(cell) {
        return value;
    }
    matlab_matrix(cell).unwrap_or_else(|| Value::String(cell.to_string()))
}

/// `[a b c]` or `[a, b, c]` as `[a, b, c]`; `[a b; c d]` (rows by `;` or line breaks) as
/// `[[a, b], [c, d]]`. Numbers must be finite.
fn matlab_matrix(cell: &str) -> Option<Value> {
    let inner = cell.strip_prefix('[')?.strip_suffix(']')?;
    let rows: Vec<Vec<f64>> = inner
        .split([';', '\n'])
        .map(str::trim)
        .filter(|row| !row.is_empty())
        .map(|row| {
            row.split(|c: char| c == ',' || c.is_whitespace())
                .filter(|x| !x.is_empty())
                .map(|x| x.parse::<f64>().ok().filter(|v| v.is_finite()))
                .collect::<Option<Vec<f64>>>()
        })
        .collect::<Option<_>>()?;
    let single_row = !inner.contains([';', '\n']);
    Some(match rows.as_slice() {
        [row] if single_row => Value::from(row.clone()),
        _ => Value::from(rows),
    })
}

fn clip(text: &str) -> String {
    crate::model::clip(text, 40)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(csv: &str, kind: Option<&str>) -> Result<Value, String> {
        let mut settings = Map::new();
        if let Some(kind) = kind {
            settings.insert("kind".into(), Value::from(kind));
        }
        request_body(csv.as_bytes(), settings)
    }

    #[test]
    fn rows_become_submissions_with_json_and_matlab_cells() {
        let csv = "id,q,submitted\n00042,\"[0, 0.5]\",\"[1 0 0 0.5;0 1 0 0;0 0 1 0;0 0 0 1]\"\n,[1 2],text\n";
        let value = body(csv, Some("fk")).expect("read");
        assert_eq!(value["kind"], "fk");
        let s = value["submissions"].as_array().expect("submissions");
        assert_eq!(s.len(), 2);
        assert_eq!(s[0]["id"], "00042");
        assert_eq!(s[0]["q"], serde_json::json!([0, 0.5]));
        assert_eq!(s[0]["submitted"][0], serde_json::json!([1.0, 0.0, 0.0, 0.5]));
        assert_eq!(s[0]["submitted"].as_array().map(Vec::len), Some(4));
        // No id: named by its line; a MATLAB row vector is a flat array; text stays text.
        assert_eq!(s[1]["id"], "row 3");
        assert_eq!(s[1]["q"], serde_json::json!([1.0, 2.0]));
        assert_eq!(s[1]["submitted"], "text");
    }

    #[test]
    fn file_columns_must_agree() {
        let csv = "id,kind,q\na,fk,[0]\nb,ik,[0]\n";
        let e = body(csv, None).expect_err("two kinds");
        assert!(e.contains("line 3") && e.contains("one kind"), "{e}");
        let agreed = body("id,kind,q\na,fk,[0]\nb,fk,[0]\n", None).expect("one kind");
        assert_eq!(agreed["kind"], "fk");
        assert!(
            body("id,kind\na,fk\n", Some("ik")).is_err(),
            "a flag and a column disagree"
        );
        let e = body("id,q\na,[0]\n", None).expect_err("no kind");
        assert!(e.contains("--kind"), "{e}");
    }

    #[test]
    fn malformed_files_are_named() {
        assert!(body("id,q\n", Some("fk")).expect_err("no rows").contains("no rows"));
        assert!(body("id,id\na,b\n", Some("fk")).expect_err("twice").contains("twice"));
        let e = body("id,q\na,[0],extra\n", Some("fk")).expect_err("ragged");
        assert!(e.contains("line 2"), "{e}");
        // A matrix with a non-number is text, which the grader then refuses by shape.
        assert_eq!(cell_value("[1 x]"), Value::from("[1 x]"));
        assert_eq!(cell_value("[1 1e999]"), Value::from("[1 1e999]"));
    }
}
