//! Compiles `cpp/pinocchio_terms.cpp` (the controller's dynamics terms from Pinocchio's C++
//! API, one call per step) against Pinocchio's and Eigen's headers, header-only: nothing of
//! Pinocchio is linked, so the headers are needed at build time only.
//!
//! Where the headers are: `PROGAUTO_PINOCCHIO_INCLUDE` (one or more directories, separated
//! by `:`), else the `cmeel.prefix/include` folder of the Python that maturin builds for
//! (`PYO3_PYTHON`, else `python3`), where the `libpinocchio` and `cmeel-eigen` wheels put
//! them (both are build requirements in pyproject.toml, so `pip install .` has them).
//! Without them, or where the file does not compile, the extension is built without the
//! native path (cfg `native_dynamics` unset; `progauto._core.NATIVE_DYNAMICS` is False and
//! `progauto.dynamics` uses Pinocchio's Python bindings), with a cargo warning
//! (`tests/test_robot.py` fails on such a build, so CI cannot pass without the path).
//! `PROGAUTO_NATIVE_DYNAMICS=0` builds without it on purpose.

use std::path::PathBuf;
use std::process::Command;

const SOURCE: &str = "cpp/pinocchio_terms.cpp";
/// The plant's calls of the native loop (no headers needed; built with SOURCE).
const MUJOCO_SOURCE: &str = "cpp/mujoco_step.cpp";

fn python_include() -> Option<Vec<PathBuf>> {
    let python = std::env::var("PYO3_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = "import sys, os\n\
        for p in sys.path:\n\
        \x20   inc = os.path.join(p, 'cmeel.prefix', 'include')\n\
        \x20   if os.path.isfile(os.path.join(inc, 'pinocchio', 'multibody.hpp')):\n\
        \x20       print(inc); break\n";
    let out = Command::new(python).args(["-c", script]).output().ok()?;
    let inc = String::from_utf8(out.stdout).ok()?;
    let inc = inc.trim();
    if inc.is_empty() {
        return None;
    }
    let inc = PathBuf::from(inc);
    Some(vec![inc.join("eigen3"), inc])
}

fn include_dirs() -> Option<Vec<PathBuf>> {
    let dirs = match std::env::var("PROGAUTO_PINOCCHIO_INCLUDE") {
        Ok(v) if !v.is_empty() => v.split(':').map(PathBuf::from).collect(),
        _ => python_include()?,
    };
    let has = |rel: &str| dirs.iter().any(|d| d.join(rel).is_file());
    (has("pinocchio/multibody.hpp") && has("Eigen/Core")).then_some(dirs)
}

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed={MUJOCO_SOURCE}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PROGAUTO_PINOCCHIO_INCLUDE");
    println!("cargo:rerun-if-env-changed=PROGAUTO_NATIVE_DYNAMICS");
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    println!("cargo::rustc-check-cfg=cfg(native_dynamics)");
    if std::env::var("PROGAUTO_NATIVE_DYNAMICS").as_deref() == Ok("0") {
        return;
    }
    let Some(dirs) = include_dirs() else {
        // A build without the headers must not be kept once they are installed: rerun
        // whenever the environment that locates them changes (pip's isolated build
        // environments change PYTHONPATH and PATH on every build). A build with them
        // reruns only when the headers themselves change (below), not on every pip build.
        for var in ["PYTHONPATH", "VIRTUAL_ENV", "CONDA_PREFIX", "PATH"] {
            println!("cargo:rerun-if-env-changed={var}");
        }
        println!(
            "cargo:warning=progauto: Pinocchio's or Eigen's C++ headers not found (pip packages \
             libpinocchio and cmeel-eigen, or PROGAUTO_PINOCCHIO_INCLUDE): building without \
             the native dynamics path (progauto.dynamics falls back to Pinocchio's Python \
             bindings, about 30 us a step slower)"
        );
        return;
    };
    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .file(SOURCE)
        .file(MUJOCO_SOURCE)
        // Header-only: the template instantiation library is not linked.
        .define("NDEBUG", None)
        // Pinocchio's exported compile definitions (its CMake config's
        // INTERFACE_COMPILE_DEFINITIONS): its joint variant needs the longer MPL lists.
        .define("BOOST_MPL_LIMIT_LIST_SIZE", "30")
        .define("BOOST_MPL_LIMIT_VECTOR_SIZE", "30")
        .define("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None)
        .define("BOOST_FUSION_INVOKE_MAX_ARITY", "12")
        // -O2 whatever the profile: the debug build is otherwise 10x slower in the loop.
        .opt_level(2)
        .warnings(false)
        .flag_if_supported("-w");
    for d in &dirs {
        build.include(d);
        for header in ["pinocchio/config.hpp", "Eigen/Core"] {
            if d.join(header).is_file() {
                println!("cargo:rerun-if-changed={}", d.join(header).display());
            }
        }
    }
    // No fused multiply-add contraction (clang's default on some targets): the native path
    // is checked against Pinocchio's Python bindings, bit for bit on the shipped scene.
    build.flag_if_supported("-ffp-contract=off");
    match build.try_compile("progauto_pinocchio") {
        Ok(()) => println!("cargo:rustc-cfg=native_dynamics"),
        Err(e) => {
            // One line: cargo reads a warning up to the end of its line.
            let e = e.to_string().replace('\n', " ");
            println!(
                "cargo:warning=progauto: {SOURCE} did not compile against the headers in \
                 {dirs:?} ({e}): building without the native dynamics path"
            );
        }
    }
}
