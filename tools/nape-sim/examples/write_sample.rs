//! Writes nape-format's sample model to the path given (for trying nape-sim by hand).
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: write_sample OUT.nape")?;
    nape_format::write_file(
        &nape_format::sample::sample_model(),
        std::path::Path::new(&path),
    )?;
    Ok(())
}
