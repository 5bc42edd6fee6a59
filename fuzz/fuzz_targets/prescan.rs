//! The streaming pre-scan alone (`model::prescan::scan` with the default limits, then
//! `ScanReport::kept_text`), the guard in front of the element reader: it must never panic and must
//! stay linear in its input. Faster per input than `upload_urdf`, so it goes deeper.
#![no_main]

use libfuzzer_sys::fuzz_target;
use urdfkin::model::prescan::scan;
use urdfkin::model::ScanLimits;

fuzz_target!(|data: &[u8]| {
    // `urdf::parse` hands the pre-scan UTF-8 text only.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(report) = scan(text, &ScanLimits::default()) {
        let mut end = 0;
        for range in &report.removed {
            assert!(range.start >= end && range.start <= range.end && range.end <= text.len(), "removed ranges: {:?}", report.removed);
            end = range.end;
        }
        let kept = report.kept_text(text);
        assert!(kept.len() <= text.len());
    }
});
