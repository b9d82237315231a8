//! Generates the equations of motion of every `models/*.ron` into OUT_DIR,
//! and of the test-only models in `tests/models/` into a separate file that
//! only the tests include (the library's `models.rs` does not change).

use std::path::Path;

fn generate(dir: &str, file: &str) {
    let models = Path::new(dir);
    println!("cargo::rerun-if-changed={dir}");
    let config = catland_codegen::Config {
        // The runtime's sines and cosines (libm's), faster than the
        // platform's (README, *Performance*).
        trig_path: Some("::catland_runtime::numerics::trig".into()),
        ..catland_codegen::Config::default()
    };
    match catland_codegen::compile_dir(models, &config) {
        Ok(generated) => {
            for input in &generated.inputs {
                println!("cargo::rerun-if-changed={}", input.display());
            }
            let out = Path::new(&std::env::var("OUT_DIR").expect("OUT_DIR")).join(file);
            std::fs::write(&out, generated.code).expect("write generated models");
        }
        Err(errors) => {
            for e in errors {
                println!("cargo::error=invalid model file {e}");
            }
        }
    }
}

fn main() {
    generate("models", "models.rs");
    generate("tests/models", "test_models.rs");
}
