//! The one error type of rendering: what the caller asked for that the renderer cannot do,
//! and what the device or a file refused.

use super::gpu::GpuError;
use crate::io::FileError;

/// Why a render, a hypothesis batch or an image file failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No GPU adapter or device.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// An input outside what the renderer accepts (an image size over the device's
    /// buffer limits, a sample count that is not a square, an instance with no mesh);
    /// the message names the value and the allowed range.
    #[error("{0}")]
    Input(String),
    /// The device failed while working (a poll or a buffer map).
    #[error("{0}")]
    Device(String),
    /// An image could not be encoded, decoded or read; the message names the file.
    #[error("{0}")]
    Image(String),
    /// A file or folder could not be written or read.
    #[error(transparent)]
    File(#[from] FileError),
    /// A glTF file could not be read.
    #[error(transparent)]
    Gltf(#[from] crate::scene::GltfError),
}
