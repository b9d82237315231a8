//! Generates the equations of motion of every `models/*.ron` into OUT_DIR.

use std::path::Path;

fn main() {
    let models = Path::new("models");
    println!("cargo::rerun-if-changed=models");
    match catland_codegen::compile_dir(models, &catland_codegen::Config::default()) {
        Ok(generated) => {
            for input in &generated.inputs {
                println!("cargo::rerun-if-changed={}", input.display());
            }
            let out = Path::new(&std::env::var("OUT_DIR").expect("OUT_DIR")).join("models.rs");
            std::fs::write(&out, generated.code).expect("write generated models");
        }
        Err(errors) => {
            for e in errors {
                println!("cargo::error=invalid model file {e}");
            }
        }
    }
}
