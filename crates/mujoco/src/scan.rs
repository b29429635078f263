//! A light scan of a user's MJCF model before MuJoCo reads it: what the model asks for is checked first, since
//! MuJoCo allocates what a model asks for and dies (SIGSEGV, an abort) when it cannot, and blocks on a file
//! that never ends.
//!
//! - The model and every file it names (`<include file>`, and the `file` attributes of meshes, textures,
//!   height fields and skins, resolved against `<compiler meshdir texturedir assetdir>` as MuJoCo does) must be
//!   regular files (not a pipe, a device or a folder) of at most [`MAX_XML_BYTES`] (XML) or
//!   [`MAX_ASSET_BYTES`] (assets); at most [`MAX_FILES`] files, included files at most [`MAX_INCLUDE_DEPTH`] deep.
//! - A height field's `nrow × ncol` at most [`MAX_HFIELD_SAMPLES`], and the same of a PNG height field's image.
//! - A texture's `width × height` (six faces of a cube or skybox) at most [`MAX_TEXTURE_PIXELS`], and the same
//!   of a PNG texture's image.
//! - `<size memory>` at most [`MAX_SIZE_MEMORY`] bytes; `<size>`'s counts (`njmax`, `nconmax`, `nstack`,
//!   `nuserdata`, `nkey`, `nuser_*`) at most [`MAX_SIZE_COUNT`].
//! - The bodies `<replicate count>` makes (the product over nested replicates), and the elements
//!   `<composite count>` and `<flexcomp count>` make, at most [`MAX_REPLICAS`].

use std::io::Read;
use std::path::{Path, PathBuf};

/// The largest MJCF file (the model and each file it includes), bytes.
pub const MAX_XML_BYTES: u64 = 16 << 20;
/// The largest asset file (a mesh, texture, height field or skin), bytes.
pub const MAX_ASSET_BYTES: u64 = 256 << 20;
/// The most files a model may name, itself included.
pub const MAX_FILES: usize = 1000;
/// The deepest nesting of `<include>`.
pub const MAX_INCLUDE_DEPTH: usize = 16;
/// The most samples of a height field (`nrow × ncol`): 64 MiB of floats.
pub const MAX_HFIELD_SAMPLES: u64 = 1 << 24;
/// The most pixels of a texture (all faces): 256 MiB of RGBA.
pub const MAX_TEXTURE_PIXELS: u64 = 1 << 26;
/// The largest `<size memory>`, bytes.
pub const MAX_SIZE_MEMORY: u64 = 1 << 30;
/// The largest of `<size>`'s counts.
pub const MAX_SIZE_COUNT: u64 = 10_000_000;
/// The most copies `<replicate>` (nested: the product), `<composite>` or `<flexcomp>` may make.
pub const MAX_REPLICAS: u64 = 100_000;

/// A reference to an asset file, resolved once every `<compiler>` has been read.
struct Asset {
    /// The element and its attribute, for messages (`mesh file`).
    what: String,
    /// The path as written.
    file: String,
    /// The folder attribute of `<compiler>` it is looked up under (`meshdir`, `texturedir`), if any.
    dir_key: Option<&'static str>,
    /// What is inside to bound: a PNG's pixels against a limit, and what they are.
    png_limit: Option<(u64, &'static str)>,
}

#[derive(Default)]
struct Scan {
    files: usize,
    assets: Vec<Asset>,
    meshdir: Option<String>,
    texturedir: Option<String>,
    assetdir: Option<String>,
}

/// Checks the MJCF file at `path` and every file it names against this module's limits, without MuJoCo;
/// the error says what is at fault (the file, element and attribute) in one line. A named file that is not
/// found is left to MuJoCo to report.
pub fn check_model(path: &Path) -> Result<(), String> {
    let mut scan = Scan::default();
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    scan.file(path, &base, 0)?;
    for a in &scan.assets {
        // Every place MuJoCo may look: the element's own folder, the others, the model's folder.
        let dirs = [a.dir_key, Some("assetdir"), Some("meshdir"), Some("texturedir")];
        let mut places: Vec<PathBuf> = dirs
            .iter()
            .flatten()
            .filter_map(|k| match *k {
                "meshdir" => scan.meshdir.as_ref(),
                "texturedir" => scan.texturedir.as_ref(),
                _ => scan.assetdir.as_ref(),
            })
            .map(|d| base.join(d).join(&a.file))
            .collect();
        places.push(base.join(&a.file));
        for p in places.iter().filter(|p| std::fs::symlink_metadata(p).is_ok()) {
            regular(p, MAX_ASSET_BYTES).map_err(|e| format!("{} `{}`: {e}", a.what, a.file))?;
            if let Some((limit, what)) = a.png_limit
                && let Some((w, h)) = png_size(p)
                && w.saturating_mul(h) > limit
            {
                return Err(format!(
                    "{} `{}`: a {w} × {h} image, {} {what}, more than the limit {limit}",
                    a.what,
                    a.file,
                    w.saturating_mul(h)
                ));
            }
        }
    }
    Ok(())
}

/// `Ok(length)` for a regular file of at most `cap` bytes; else why not.
fn regular(p: &Path, cap: u64) -> Result<u64, String> {
    let shown = p.display();
    match std::fs::metadata(p) {
        Err(_) => Err(format!("{shown}: no such file")),
        Ok(m) if m.is_dir() => Err(format!("{shown} is a folder, not a file")),
        Ok(m) if !m.is_file() => Err(format!("{shown} is not a regular file (a device or a pipe?)")),
        Ok(m) if m.len() > cap => Err(format!("{shown} is {} bytes, more than the limit {cap}", m.len())),
        Ok(m) => Ok(m.len()),
    }
}

/// A PNG's width and height from its header, if `p` is a PNG.
fn png_size(p: &Path) -> Option<(u64, u64)> {
    let mut head = [0u8; 24];
    std::fs::File::open(p).ok()?.read_exact(&mut head).ok()?;
    if &head[..8] != b"\x89PNG\r\n\x1a\n" || &head[12..16] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u64::from(u32::from_be_bytes([b[0], b[1], b[2], b[3]]));
    Some((be(&head[16..20]), be(&head[20..24])))
}

/// An attribute as an unsigned count; `Err` for a number that is negative or not a whole number. A missing
/// attribute is `None`.
fn count(node: roxmltree::Node, attr: &str) -> Result<Option<u64>, String> {
    let Some(v) = node.attribute(attr) else { return Ok(None) };
    let v = v.trim();
    // MuJoCo reads counts as integers; a huge value is refused rather than wrapped.
    v.parse::<u64>().map(Some).or_else(|_| match v.parse::<i64>() {
        Ok(n) if n < 0 => Ok(None),
        _ => Err(format!("<{}> {attr}=\"{v}\" is not a whole number", node.tag_name().name())),
    })
}

/// The product of an attribute's whitespace-separated counts (`count="10 10 1"`).
fn counts_product(node: roxmltree::Node, attr: &str) -> Option<u64> {
    let v = node.attribute(attr)?;
    Some(v.split_whitespace().map(|x| x.parse::<u64>().unwrap_or(u64::MAX)).fold(1u64, u64::saturating_mul))
}

/// `<size memory>`: a number of bytes with an optional K, M, G, T, P or E (powers of 1024); `None` for `-1`
/// (MuJoCo's default).
fn memory_bytes(v: &str) -> Result<Option<u64>, String> {
    let v = v.trim();
    if v == "-1" {
        return Ok(None);
    }
    let (num, mult) = match v.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let shift = match c.to_ascii_uppercase() {
                'K' => 10,
                'M' => 20,
                'G' => 30,
                'T' => 40,
                'P' => 50,
                'E' => 60,
                _ => return Err(format!("<size> memory=\"{v}\": unknown suffix `{c}`")),
            };
            (&v[..i], 1u64 << shift)
        }
        _ => (v, 1),
    };
    let n = num.trim().parse::<u64>().map_err(|_| format!("<size> memory=\"{v}\" is not a size"))?;
    Ok(Some(n.saturating_mul(mult)))
}

/// Checks a `<size>` element: its `memory` and its counts of buffers and user data within their limits.
fn check_size(node: roxmltree::Node) -> Result<(), String> {
    if let Some(m) = node.attribute("memory")
        && let Some(b) = memory_bytes(m)?
        && b > MAX_SIZE_MEMORY
    {
        return Err(format!("<size> memory=\"{m}\" is {b} bytes, more than the limit {MAX_SIZE_MEMORY}"));
    }
    for a in node.attributes() {
        let k = a.name();
        if (matches!(k, "njmax" | "nconmax" | "nstack" | "nuserdata" | "nkey") || k.starts_with("nuser_"))
            && let Some(n) = count(node, k)?
            && n > MAX_SIZE_COUNT
        {
            return Err(format!("<size> {k}=\"{n}\" is more than the limit {MAX_SIZE_COUNT}"));
        }
    }
    Ok(())
}

impl Scan {
    /// Reads the MJCF file `path` (an `<include>` of depth `depth`) and checks its elements; included files
    /// are resolved against `base`, the model's folder.
    fn file(&mut self, path: &Path, base: &Path, depth: usize) -> Result<(), String> {
        self.files += 1;
        if self.files > MAX_FILES {
            return Err(format!("names more than {MAX_FILES} files"));
        }
        regular(path, MAX_XML_BYTES)?;
        let mut text = String::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_XML_BYTES + 1).read_to_string(&mut text))
            .map_err(|e| format!("{}: {}", path.display(), e.kind()))?;
        if text.len() as u64 > MAX_XML_BYTES {
            return Err(format!("{} grew past the limit {MAX_XML_BYTES} bytes while read", path.display()));
        }
        let opts = roxmltree::ParsingOptions { allow_dtd: true, nodes_limit: 10_000_000, ..Default::default() };
        let doc = roxmltree::Document::parse_with_options(&text, opts)
            .map_err(|e| format!("{}: not well-formed XML: {e}", path.display()))?;
        self.element(doc.root_element(), base, depth, 1)
    }

    /// Checks `node` and its descendants; `replicas` is the product of the enclosing `<replicate>` counts.
    fn element(&mut self, node: roxmltree::Node, base: &Path, depth: usize, replicas: u64) -> Result<(), String> {
        let tag = node.tag_name().name();
        let name = node.attribute("name").map(|n| format!(" `{n}`")).unwrap_or_default();
        let mut replicas = replicas;
        match tag {
            "include" => {
                let Some(file) = node.attribute("file") else { return Err("<include> without a file".into()) };
                if depth + 1 > MAX_INCLUDE_DEPTH {
                    return Err(format!("<include file=\"{file}\">: includes nested deeper than {MAX_INCLUDE_DEPTH}"));
                }
                // MuJoCo resolves an include against the model's folder; one it does not find, it reports.
                let p = base.join(file);
                if std::fs::symlink_metadata(&p).is_ok() {
                    self.file(&p, base, depth + 1).map_err(|e| format!("<include file=\"{file}\">: {e}"))?;
                }
            }
            "compiler" => {
                for (k, slot) in [
                    ("meshdir", &mut self.meshdir),
                    ("texturedir", &mut self.texturedir),
                    ("assetdir", &mut self.assetdir),
                ] {
                    if let Some(d) = node.attribute(k) {
                        *slot = Some(d.to_string());
                    }
                }
            }
            "size" => check_size(node)?,
            "hfield" if node.parent_element().is_some_and(|p| p.tag_name().name() == "asset") => {
                self.hfield(node, &name)?;
            }
            "texture" if node.parent_element().is_some_and(|p| p.tag_name().name() == "asset") => {
                self.texture(node, &name)?;
            }
            "mesh" if node.parent_element().is_some_and(|p| p.tag_name().name() == "asset") => {
                self.asset(node, "mesh", Some("meshdir"), None);
            }
            "skin" => self.asset(node, "skin", Some("meshdir"), None),
            "replicate" => {
                let n = count(node, "count")?.unwrap_or(1);
                replicas = replicas.saturating_mul(n);
                if replicas > MAX_REPLICAS {
                    return Err(format!(
                        "<replicate> count=\"{n}\" makes {replicas} copies (with the replicates around it), more than \
                         the limit {MAX_REPLICAS}"
                    ));
                }
            }
            "composite" | "flexcomp" => {
                if let Some(n) = counts_product(node, "count")
                    && n > MAX_REPLICAS
                {
                    return Err(format!(
                        "<{tag}{name}> count=\"{}\" makes {n} elements, more than the limit {MAX_REPLICAS}",
                        node.attribute("count").unwrap_or_default()
                    ));
                }
                if tag == "flexcomp" {
                    self.asset(node, "flexcomp", Some("meshdir"), None);
                }
            }
            _ => {}
        }
        for child in node.children().filter(roxmltree::Node::is_element) {
            self.element(child, base, depth, replicas)?;
        }
        Ok(())
    }

    /// Checks an asset `<hfield>` (`name` as its tag shows it in a message): its samples bounded, then its
    /// file noted.
    fn hfield(&mut self, node: roxmltree::Node, name: &str) -> Result<(), String> {
        let (r, c) = (count(node, "nrow")?.unwrap_or(0), count(node, "ncol")?.unwrap_or(0));
        let n = r.saturating_mul(c);
        if n > MAX_HFIELD_SAMPLES {
            return Err(format!(
                "<hfield{name}> nrow × ncol = {r} × {c} = {n} samples, more than the limit {MAX_HFIELD_SAMPLES}"
            ));
        }
        self.asset(node, "hfield", None, Some((MAX_HFIELD_SAMPLES, "samples")));
        Ok(())
    }

    /// Checks an asset `<texture>` (`name` as its tag shows it in a message): its pixels bounded (six faces
    /// for a cube or skybox), then its files noted.
    fn texture(&mut self, node: roxmltree::Node, name: &str) -> Result<(), String> {
        let (w, h) = (count(node, "width")?.unwrap_or(0), count(node, "height")?.unwrap_or(0));
        let faces = match node.attribute("type") {
            Some("cube") | Some("skybox") => 6,
            _ => 1,
        };
        let n = w.saturating_mul(h).saturating_mul(faces);
        if n > MAX_TEXTURE_PIXELS {
            return Err(format!(
                "<texture{name}> width × height = {w} × {h}{} = {n} pixels, more than the limit {MAX_TEXTURE_PIXELS}",
                if faces > 1 { " × 6 faces" } else { "" }
            ));
        }
        self.asset(node, "texture", Some("texturedir"), Some((MAX_TEXTURE_PIXELS, "pixels")));
        Ok(())
    }

    /// Notes the files `node` names (`file`, and a cube texture's six `file*`), to check once the folders of
    /// `<compiler>` are known.
    fn asset(
        &mut self,
        node: roxmltree::Node,
        tag: &str,
        dir_key: Option<&'static str>,
        png_limit: Option<(u64, &'static str)>,
    ) {
        for a in node.attributes().filter(|a| a.name() == "file" || (tag == "texture" && a.name().starts_with("file")))
        {
            if a.value().trim().is_empty() {
                continue;
            }
            self.assets.push(Asset {
                what: format!("<{tag}> {}", a.name()),
                file: a.value().to_string(),
                dir_key,
                png_limit,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sizes_read_as_mujoco_reads_them() {
        assert_eq!(memory_bytes("-1").unwrap(), None);
        assert_eq!(memory_bytes("100").unwrap(), Some(100));
        assert_eq!(memory_bytes("10K").unwrap(), Some(10 << 10));
        assert_eq!(memory_bytes("4m").unwrap(), Some(4 << 20));
        assert_eq!(memory_bytes("2G").unwrap(), Some(2 << 30));
        assert_eq!(memory_bytes("1E").unwrap(), Some(1 << 60));
        assert_eq!(memory_bytes("99999E").unwrap(), Some(u64::MAX));
        assert!(memory_bytes("1X").is_err() && memory_bytes("lots").is_err());
    }
}
