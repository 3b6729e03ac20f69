//! The daemon suggests a file name for each export; it is the daemon's
//! word, not the user's, so it may only name a file in the directory the
//! user chose: only its last component is kept, and a name with `..` in it
//! is refused outright rather than guessed at.

use crate::exit::{Failure, INTERNAL};

/// The part of `suggested` that is safe to create in the output directory.
pub fn safe_file_name(suggested: &str) -> Result<String, Failure> {
    let refuse = |why: &str| {
        Failure::new(
            INTERNAL,
            format!(
                "the daemon suggested the file name {suggested:?}, which {why}; nothing was \
                 written (give -o FILE to choose the name)"
            ),
        )
    };
    if suggested.split(['/', '\\']).any(|c| c == "..") {
        return Err(refuse("climbs out of the output directory"));
    }
    let last = suggested
        .rsplit(['/', '\\'])
        .next()
        .unwrap_or("")
        .to_string();
    if last.is_empty() || last == "." {
        return Err(refuse("names no file"));
    }
    if last.chars().any(|c| c.is_control()) {
        return Err(refuse("holds control characters"));
    }
    Ok(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_last_component_is_kept_and_dot_dot_is_refused() {
        assert_eq!(
            safe_file_name("cube-1.hex.mesh").unwrap(),
            "cube-1.hex.mesh"
        );
        assert_eq!(safe_file_name("/etc/passwd").unwrap(), "passwd");
        assert_eq!(safe_file_name("a/b/c.vtk").unwrap(), "c.vtk");
        assert_eq!(safe_file_name("C:\\x\\y.vtu").unwrap(), "y.vtu");
        for bad in [
            "../x", "..", "a/../b", "..\\x", "", "/", "dir/", ".", "a\nb",
        ] {
            let e = safe_file_name(bad).unwrap_err();
            assert!(e.message.contains("nothing was written"), "{bad:?}: {e}");
        }
    }
}
