//! The committed header `include/fastarm.h` is what cbindgen generates from the sources now.
//! `make header` (FASTARM_WRITE_HEADER=1) rewrites it.

use std::path::Path;

#[test]
fn committed_header_is_up_to_date() -> Result<(), Box<dyn std::error::Error>> {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))?;
    let mut generated = Vec::new();
    cbindgen::Builder::new().with_crate(crate_dir).with_config(config).generate()?.write(&mut generated);
    let path = crate_dir.join("include/fastarm.h");
    if std::env::var_os("FASTARM_WRITE_HEADER").is_some() {
        std::fs::write(&path, &generated)?;
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(committed == generated, "{} is out of date: run `make header` and commit it", path.display());
    Ok(())
}
