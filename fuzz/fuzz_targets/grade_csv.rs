//! `urdfkin grade --submissions FILE.csv`: the first byte picks the command line's flags
//! (`--kind`, `--angle-unit`, `--tip`), the rest is the file; `grade_csv::request_body`, then
//! `parse_json::<GradeRequest>` of its JSON and the grading on the built-in robot.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    urdfkin_fuzz::on_server_stack(data, urdfkin_fuzz::grade_csv);
});
