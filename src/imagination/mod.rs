//! X and U, imagination: from scene graphs to physical scenes. For now the shape
//! library and the embedded demo scenes built from it.

pub mod actions;
pub mod bodies;
pub mod compiler;
pub mod demo_scenes;
pub mod family;
pub mod robot;
pub mod shapes;
