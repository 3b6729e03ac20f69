//! Mesh names come from clients and are shown to every client (ListMeshes,
//! logs, error messages), so they are short and printable: two names of
//! 15 MiB would make ListMeshes exceed any message limit, and control
//! characters would let a name rewrite a terminal or a log line.

use tonic::Status;

/// The longest mesh name accepted, in bytes.
pub const MAX_NAME_BYTES: usize = 256;

/// Refuses a mesh name that is too long or not printable.
pub fn check_mesh_name(name: &str) -> Result<(), Status> {
    if name.len() > MAX_NAME_BYTES {
        return Err(Status::invalid_argument(format!(
            "the mesh name is {} bytes; at most {MAX_NAME_BYTES} are accepted",
            name.len()
        )));
    }
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return Err(Status::invalid_argument(format!(
            "the mesh name holds the control character {:?}; names must be printable",
            c
        )));
    }
    Ok(())
}

/// A caller's identifier cut short for an error message.
pub fn shown(id: &str) -> String {
    const MAX: usize = 100;
    match id.char_indices().nth(MAX) {
        Some((i, _)) => format!("{:?}...", &id[..i]),
        None => format!("{id:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_or_unprintable_names_are_refused() {
        assert!(check_mesh_name("bent tube (v2).mesh").is_ok());
        assert!(check_mesh_name("Würfel.mesh").is_ok());
        assert!(check_mesh_name(&"x".repeat(MAX_NAME_BYTES)).is_ok());
        let e = check_mesh_name(&"x".repeat(MAX_NAME_BYTES + 1)).unwrap_err();
        assert!(e.message().contains("257 bytes"), "{e:?}");
        assert!(check_mesh_name("a\nb").is_err());
        assert!(check_mesh_name("a\u{1b}[2Jb").is_err());
        assert_eq!(shown(&"y".repeat(500)).len(), 105);
    }
}
