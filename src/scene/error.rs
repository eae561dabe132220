//! Why a scene could not be read, found in or written.

use std::path::PathBuf;

/// Why a scene could not be read, found in or written.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A glTF file that could not be turned into a scene.
    #[error(transparent)]
    Gltf(#[from] GltfError),
    /// A PLY file that could not be read; the message names the file and the line.
    #[error("{0}")]
    Ply(String),
    /// The scene has no camera of the name asked for; the message lists those it has.
    #[error("{0}")]
    NoCamera(String),
    /// A scene that cannot be written as glTF (a texture whose size does not match
    /// its data).
    #[error("{0}")]
    Encode(String),
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}

/// A glTF file that could not be turned into a scene.
#[derive(Debug, thiserror::Error)]
#[error("{}: {what}", file.display())]
pub struct GltfError {
    /// The file being loaded.
    pub file: PathBuf,
    /// What went wrong, naming the node, mesh or material.
    pub what: String,
}

impl GltfError {
    /// A problem with the file's content, before the loader names the file and the node.
    pub(super) fn content(what: String) -> GltfError {
        GltfError {
            file: PathBuf::new(),
            what,
        }
    }
}
