//! Every JSON request body, through `parse_json` into each endpoint's request type (fk, ik,
//! jacobian, dynamics, grade, exercises, robots upload), the handlers' per-item decoding of
//! batches (`targets`, `samples`, `submissions`), and `POST /grade` on the built-in robot
//! down to its rendered answer. Runs on a thread with the server's 2 MiB stack.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    urdfkin_fuzz::on_server_stack(data, urdfkin_fuzz::json_requests);
});
