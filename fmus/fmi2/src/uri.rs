//! `fmuResourceLocation` parsing. Hosts send `file:///abs/path`, `file:/abs/path`,
//! `file://localhost/abs/path`, with or without a trailing slash, percent-encoded (fmpy uses
//! Python's `Path.as_uri()`, libcosim its own encoder). Written by hand: the `url` crate would
//! pull in IDNA tables for what is a dozen lines of RFC 8089 for local paths.

use std::path::PathBuf;

/// The local folder a `file:` URI names. Errors say what is wrong with the URI.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file:")
        .or_else(|| uri.strip_prefix("FILE:"))
        .ok_or_else(|| format!("resource location `{uri}` is not a file: URI"))?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        // authority form: file://host/path; only an empty host or localhost is local
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "resource location `{uri}` names the remote host `{host}`"
            ));
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("resource location `{uri}` is not an absolute path"));
    }
    let decoded = percent_decode(path).map_err(|e| format!("resource location `{uri}`: {e}"))?;
    let trimmed = if decoded.len() > 1 {
        decoded.trim_end_matches('/')
    } else {
        &decoded
    };
    Ok(PathBuf::from(if trimmed.is_empty() {
        "/"
    } else {
        trimmed
    }))
}

fn percent_decode(s: &str) -> Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent escape at byte {i}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "percent escapes do not decode to UTF-8".to_string())
}

/// The `file:///…/` URI of a local absolute path (percent-encoding what RFC 3986 requires), as
/// an importer passes it to fmi2Instantiate.
pub fn path_to_file_uri(path: &std::path::Path) -> String {
    let mut out = String::from("file://");
    for b in path.to_string_lossy().as_bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                out.push(*b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    if !out.ends_with('/') {
        out.push('/');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_every_local_form() {
        for uri in [
            "file:///tmp/fmu/resources",
            "file:///tmp/fmu/resources/",
            "file:/tmp/fmu/resources",
            "file:/tmp/fmu/resources/",
            "file://localhost/tmp/fmu/resources",
            "file://LOCALHOST/tmp/fmu/resources/",
            "file:///tmp/f%6Du/resources",
        ] {
            assert_eq!(
                file_uri_to_path(uri).unwrap(),
                PathBuf::from("/tmp/fmu/resources"),
                "{uri}"
            );
        }
    }

    #[test]
    fn decodes_percent_escapes() {
        assert_eq!(
            file_uri_to_path("file:///tmp/my%20fmu/r%C3%A9sources/").unwrap(),
            PathBuf::from("/tmp/my fmu/résources")
        );
    }

    #[test]
    fn refuses_what_is_not_a_local_file_uri() {
        for uri in [
            "http://example.com/r",
            "/tmp/plain/path",
            "file://server/share",
            "file:relative/path",
            "file:///bad%zzescape",
            "file:///bad%C3",
        ] {
            assert!(file_uri_to_path(uri).is_err(), "{uri}");
        }
    }

    #[test]
    fn round_trips_with_the_encoder() {
        let p = std::path::Path::new("/tmp/a b/ü%x");
        let uri = path_to_file_uri(p);
        assert_eq!(uri, "file:///tmp/a%20b/%C3%BC%25x/");
        assert_eq!(file_uri_to_path(&uri).unwrap(), p);
    }
}
