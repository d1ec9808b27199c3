//! `include/softcatch.h` is what cbindgen generates from the crate today: a header that
//! lags the ABI would let C callers misread the structs. `SOFTCATCH_BLESS=1` rewrites it.

use std::path::Path;

#[test]
fn the_committed_header_is_what_cbindgen_generates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8");
    let path = dir.join("include/softcatch.h");
    if std::env::var_os("SOFTCATCH_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write the header");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let first = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(committed.lines().count().min(generated.lines().count()));
        panic!(
            "core/capi/include/softcatch.h is out of date (first difference at line {}); \
             regenerate it with `SOFTCATCH_BLESS=1 cargo test -p softcatch-capi --test header`",
            first + 1
        );
    }
}

/// The header asks for 1 MiB of stack for `softcatch_catcher_new`, which builds the catcher
/// there before boxing it: the catcher must stay well inside that.
#[test]
fn the_catcher_fits_the_stack_the_header_asks_for() {
    let size = size_of::<softcatch::SoftcatchCatcher>();
    assert!(
        size <= 256 * 1024,
        "SoftcatchCatcher is {size} bytes: update the stack the header asks for"
    );
}
