//! Fuzz target: arbitrary bytes as an experiment config (TOML and JSON),
//! then validation. Nothing reachable from a config file may panic.
#![no_main]

use horde::config::{environment_from_str, ExperimentConfig};
use libfuzzer_sys::fuzz_target;

// Link every plugin so that their `type`s are reachable from the fuzzer.
use horde_cartpole as _;
use horde_mountain_car as _;
use horde_potentials as _;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(cfg) = ExperimentConfig::from_toml_str(text, "fuzz.toml") {
        if let Ok(exp) = cfg.build("fuzz.toml") {
            // a config that validates must also build a Horde without panicking
            // (keep the fuzzer fast: only for small feature counts)
            let small = exp.config().features.num_features() <= 100_000
                && exp.demons().len() <= 64;
            if small {
                let _ = exp.new_horde();
            }
        }
    }
    if let Ok(cfg) = ExperimentConfig::from_json_str(text, "fuzz.json") {
        let _ = cfg.build("fuzz.json");
    }
    // environment-only configs go through the rollout loader
    let _ = environment_from_str(text, "fuzz-env.toml");
});
