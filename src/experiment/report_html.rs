//! `report.html`: one self-contained page (no external files or scripts)
//! with the comparison table, the figures and the animation, all embedded
//! as data URIs.

use std::fmt::Write as _;
use std::path::Path;

use crate::experiment::error::{ProductError, file};
use base64::Engine as _;
use base64::engine::general_purpose::STANDARD;

/// One row of the comparison with the paper (SPEC.md §8).
#[derive(Clone, Debug)]
pub struct Row {
    pub quantity: String,
    pub paper: String,
    pub ours: String,
    pub ratio: String,
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn data_uri(path: &Path) -> Result<String, ProductError> {
    let bytes = std::fs::read(path).map_err(file(path))?;
    let mime = match path.extension().and_then(|e| e.to_str()) {
        Some("png") => "image/png",
        Some("gif") => "image/gif",
        Some("svg") => "image/svg+xml",
        _ => "application/octet-stream",
    };
    Ok(format!("data:{mime};base64,{}", STANDARD.encode(bytes)))
}

/// Writes the page: `sections` are (heading, paragraph) notes shown above
/// the figures; `figures` PNG files with their captions; `animation` a GIF.
pub fn write_report(
    path: &Path,
    title: &str,
    rows: &[Row],
    sections: &[(String, String)],
    figures: &[(String, &Path)],
    animation: Option<&Path>,
) -> Result<(), ProductError> {
    let mut html = String::new();
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>body{{font-family:sans-serif;max-width:1250px;margin:2em auto;}}\
         table{{border-collapse:collapse;}}td,th{{border:1px solid #999;padding:4px 8px;text-align:left;}}\
         img{{max-width:100%;}}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(title),
        escape(title)
    );
    html.push_str("<h2>Paper and ours</h2>\n<table>\n<tr><th>quantity</th><th>paper</th><th>ours</th><th>ours / paper</th></tr>\n");
    for r in rows {
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.quantity),
            escape(&r.paper),
            escape(&r.ours),
            escape(&r.ratio)
        );
    }
    html.push_str("</table>\n");
    for (heading, text) in sections {
        let _ = writeln!(
            html,
            "<h2>{}</h2>\n<p>{}</p>",
            escape(heading),
            escape(text)
        );
    }
    if let Some(gif) = animation {
        let _ = writeln!(
            html,
            "<h2>Animation</h2>\n<img alt=\"landing animation\" src=\"{}\">",
            data_uri(gif)?
        );
    }
    html.push_str("<h2>Figures</h2>\n");
    for (caption, png) in figures {
        let _ = writeln!(
            html,
            "<figure><img alt=\"{0}\" src=\"{1}\"><figcaption>{0}</figcaption></figure>",
            escape(caption),
            data_uri(png)?
        );
    }
    html.push_str("</body>\n</html>\n");
    std::fs::write(path, html).map_err(file(path))
}
