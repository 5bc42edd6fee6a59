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

/// Columns of one submission.
const SUBMISSION_COLUMNS: [&str; 6] = ["id", "q", "qd", "qdd", "target", "submitted"];

/// The `POST /grade` body for the CSV `text`; `settings` are the top-level fields given
/// otherwise (the command line's flags), which the file's own columns must agree with.
pub fn request_body(text: &[u8], mut settings: Map<String, Value>) -> Result<Value, String> {
    let text = text.strip_prefix("\u{feff}".as_bytes()).unwrap_or(text);
    if text.iter().all(u8::is_ascii_whitespace) {
        return Err("the file is empty: a header row (id, q, target, submitted, …) and one row per submission".into());
    }
    // Spreadsheets set to a decimal comma save CSV with semicolons.
    let first_line = text.split(|&b| b == b'\n').next().unwrap_or_default();
    let delimiter = if !first_line.contains(&b',') && first_line.contains(&b';') {
        b';'
    } else {
        b','
    };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .flexible(true)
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
        if !SUBMISSION_COLUMNS.contains(&name.as_str()) && !FILE_COLUMNS.contains(&name.as_str()) {
            let hint = match name.as_str() {
                "answer" | "answers" | "solution" | "solutions" | "pose" => "; the answer's column is \"submitted\"",
                "student" | "name" | "student_id" | "email" => "; the student's column is \"id\"",
                _ => "",
            };
            return Err(format!(
                "unknown column \"{}\"{hint}; the columns are {} (and kind, base, tip, angle_unit for the whole file)",
                clip(name),
                SUBMISSION_COLUMNS.join(", ")
            ));
        }
    }
    // Where each file-wide value came from, to say so when another row or a flag disagrees.
    let mut given_by: Map<String, Value> = settings
        .keys()
        .map(|k| (k.clone(), Value::from(format!("--{}", k.replace('_', "-")))))
        .collect();
    let mut submissions = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| match e.position() {
            Some(p) => format!("line {}: {e}", p.line()),
            None => e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() && !(record.len() == 1 && record.iter().all(str::is_empty)) {
            let separator = if delimiter == b';' {
                "read with semicolons, as the header has no commas; a semicolon"
            } else {
                "a comma"
            };
            return Err(format!(
                "line {line} has {} cells, the header {} ({separator} inside a cell needs the cell in double quotes)",
                record.len(),
                header.len()
            ));
        }
        let mut submission = Map::new();
        for (name, cell) in header.iter().zip(record.iter()) {
            if cell.is_empty() {
                continue;
            }
            if FILE_COLUMNS.contains(&name.as_str()) {
                let value = Value::String(cell.to_string());
                match settings.get(name) {
                    Some(given) if *given != value => {
                        let source = given_by.get(name).and_then(Value::as_str).unwrap_or("an earlier row");
                        return Err(format!(
                            "line {line}: \"{}\" is {}, but {given} in {source}: one file grades one {}",
                            clip(name),
                            clip(cell),
                            if name == "kind" { "kind" } else { "chain" }
                        ));
                    }
                    Some(_) => {}
                    None => {
                        given_by.insert(name.clone(), Value::from(format!("line {line}")));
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

/// `[a b c]` or `[a, b, c]` as `[a, b, c]`, and so is the column `[a; b; c]`; `[a b; c d]`
/// (rows by `;` or line breaks) as `[[a, b], [c, d]]`. `NaN` and `Inf` become `null`, which
/// the grader refuses in its place (as it does MATLAB's `jsonencode` output).
fn matlab_matrix(cell: &str) -> Option<Value> {
    let inner = cell.strip_prefix('[')?.strip_suffix(']')?;
    let rows: Vec<Vec<f64>> = inner
        .split([';', '\n'])
        .map(str::trim)
        .filter(|row| !row.is_empty())
        .map(|row| {
            row.split(|c: char| c == ',' || c.is_whitespace())
                .filter(|x| !x.is_empty())
                .map(|x| x.parse::<f64>().ok())
                .collect::<Option<Vec<f64>>>()
        })
        .collect::<Option<_>>()?;
    let number = |v: f64| if v.is_finite() { Value::from(v) } else { Value::Null };
    let numbers = |r: &[f64]| Value::Array(r.iter().map(|&v| number(v)).collect());
    let single_row = !inner.contains([';', '\n']);
    let column = rows.len() > 1 && rows.iter().all(|r| r.len() == 1);
    Some(match rows.as_slice() {
        [row] if single_row => numbers(row),
        _ if column => Value::Array(rows.iter().map(|r| number(r[0])).collect()),
        _ => Value::Array(rows.iter().map(|r| numbers(r)).collect()),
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
        assert!(
            e.contains("line 3") && e.contains("in line 2") && e.contains("one kind"),
            "{e}"
        );
        let agreed = body("id,kind,q\na,fk,[0]\nb,fk,[0]\n", None).expect("one kind");
        assert_eq!(agreed["kind"], "fk");
        let e = body("id,kind\na,fk\n", Some("ik")).expect_err("a flag and a column disagree");
        assert!(e.contains("in --kind"), "{e}");
        let e = body("id,q\na,[0]\n", None).expect_err("no kind");
        assert!(e.contains("--kind"), "{e}");
    }

    #[test]
    fn malformed_files_are_named() {
        assert!(body("id,q\n", Some("fk")).expect_err("no rows").contains("no rows"));
        assert!(body("id,id\na,b\n", Some("fk")).expect_err("twice").contains("twice"));
        let e = body("id,q\na,[0],extra\n", Some("fk")).expect_err("ragged");
        assert!(e.contains("line 2 has 3 cells"), "{e}");
        // A matrix with a non-number is text, which the grader then refuses by shape; NaN
        // and Inf are null, refused in their place.
        assert_eq!(cell_value("[1 x]"), Value::from("[1 x]"));
        assert_eq!(
            cell_value("[1 NaN;0 1e999]"),
            serde_json::json!([[1.0, null], [0.0, null]])
        );
        // A column vector, as mat2str writes one, is a vector.
        assert_eq!(cell_value("[0.5;1;-0.8]"), serde_json::json!([0.5, 1.0, -0.8]));
        // Semicolons for a spreadsheet with decimal commas; unknown columns and ragged rows
        // name what is wrong.
        let semicolons = body("id;q;submitted\na;[0 0];[1 2]\n", Some("fk")).expect("semicolons");
        assert_eq!(semicolons["submissions"][0]["q"], serde_json::json!([0.0, 0.0]));
        let e = body("id,answer\na,[1 2]\n", Some("fk")).expect_err("answer");
        assert!(e.contains("\"submitted\""), "{e}");
        assert!(body("", Some("fk")).expect_err("empty").contains("empty"));
    }
}
