//! `POST /robots` with an XML body: the handler's checks, `urdf::parse` (pre-scan, element
//! reader, semantic checks) with the default limits, `RobotKinematics::new`, the memory budget and
//! the summary it answers; the model's documented invariants are asserted on every robot
//! that parses. Runs on a thread with the server's 2 MiB stack.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    urdfkin_fuzz::on_server_stack(data, urdfkin_fuzz::upload_body);
});
