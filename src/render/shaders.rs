//! The WGSL sources of the kernels: each kernel's file after the includes every kernel
//! shares (geometry, the scene's texel layout, the targets).

/// WGSL sources: the shared includes, then each kernel file.
pub fn geometry_source(kernel: &str) -> String {
    let body = match kernel {
        "render_geometry" => include_str!("../../shaders/render_geometry.wgsl"),
        "render_hypotheses" => include_str!("../../shaders/hypotheses.wgsl"),
        "render_and_score" => concat!(
            include_str!("../../shaders/hypotheses.wgsl"),
            "\n",
            include_str!("../../shaders/hypothesis_scores.wgsl")
        ),
        "splat" => include_str!("../../shaders/splat.wgsl"),
        "raster" => include_str!("../../shaders/raster.wgsl"),
        "fit_score" => include_str!("../../shaders/fit_score.wgsl"),
        // The grouping kernels share the edge kernels' bindings and helpers.
        "edges" => concat!(
            include_str!("../../shaders/edges.wgsl"),
            "\n",
            include_str!("../../shaders/regions.wgsl")
        ),
        _ => include_str!("../../shaders/score.wgsl"),
    };
    [
        include_str!("../../shaders/geometry.wgsl"),
        include_str!("../../shaders/scene.wgsl"),
        include_str!("../../shaders/targets.wgsl"),
        body,
    ]
    .join("\n")
}
