//! Shader checks that need no GPU: every WGSL program validates with naga, and every
//! `#[repr(C)]` twin in `render::layout` has the size and field offsets of its WGSL struct.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use naivphys::perception::layout::*;
use naivphys::render::layout::*;
use std::mem::{offset_of, size_of};

fn module(src: &str) -> naga::Module {
    let module =
        naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
    Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
    module
}

#[test]
fn every_shader_program_validates() {
    module(&naivphys::render::tracer::tracer_source());
    module(&naivphys::render::optics_test_source());
    for kernel in [
        "render_geometry",
        "render_hypotheses",
        "render_and_score",
        "splat",
        "raster",
        "score",
        "fit_score",
        "edges",
    ] {
        module(&naivphys::render::geometry::geometry_source(kernel));
    }
}

/// (size, member offsets) of the WGSL struct `name`.
fn wgsl_layout(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    for (handle, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name)
            && let naga::TypeInner::Struct { members, .. } = &ty.inner
        {
            let offsets = members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect();
            return (layouter[handle].size, offsets);
        }
    }
    panic!("no WGSL struct {name}");
}

macro_rules! check_layout {
    ($module:expr, $wgsl:literal, $rust:ty, [$(($wname:literal, $field:ident)),* $(,)?]) => {{
        let (size, offsets) = wgsl_layout($module, $wgsl);
        assert_eq!(size as usize, size_of::<$rust>(), "size of {}", $wgsl);
        $(
            let off = offsets.iter().find(|(n, _)| n == $wname).unwrap_or_else(|| panic!("{}.{}", $wgsl, $wname)).1;
            assert_eq!(off as usize, offset_of!($rust, $field), "offset of {}.{}", $wgsl, $wname);
        )*
    }};
}

#[test]
fn host_structs_match_wgsl_layouts() {
    let m = module(&naivphys::render::tracer::tracer_source());
    check_layout!(
        &m,
        "Frame",
        GpuFrame,
        [
            ("width", width),
            ("groups_x", groups_x),
            ("sample_index", sample_index),
            ("roi_x", roi_x),
            ("roi_step", roi_step),
            ("background", background),
            ("light_dir", light_dir),
            ("ambient", ambient)
        ]
    );
    check_layout!(
        &m,
        "BvhNode",
        GpuBvhNode,
        [
            ("lo", lo),
            ("prim_count", prim_count),
            ("hi", hi),
            ("first_index", first_index)
        ]
    );
    check_layout!(
        &m,
        "Triangle",
        GpuTriangle,
        [
            ("v0", v0),
            ("uv0", uv0),
            ("e1", e1),
            ("uv1", uv1),
            ("e2", e2),
            ("uv2", uv2)
        ]
    );
    check_layout!(
        &m,
        "MeshRecord",
        GpuMesh,
        [
            ("node_offset", node_offset),
            ("tri_offset", tri_offset),
            ("node_count", node_count),
            ("tri_count", tri_count)
        ]
    );
    check_layout!(
        &m,
        "Material",
        GpuMaterial,
        [
            ("base_color", base_color),
            ("absorption", absorption),
            ("kind", kind),
            ("texture", texture)
        ]
    );
    check_layout!(
        &m,
        "Instance",
        GpuInstance,
        [
            ("object_from_world_0", object_from_world),
            ("world_lo", world_lo),
            ("mesh", mesh),
            ("world_hi", world_hi),
            ("material", material),
            ("output_id", output_id),
            ("flags", flags)
        ]
    );
    check_layout!(
        &m,
        "View",
        GpuView,
        [
            ("world_from_camera_0", world_from_camera),
            ("intrinsics", intrinsics),
            ("instance_offset", instance_offset),
            ("instance_count", instance_count),
            ("tlas_offset", tlas_offset),
            ("tlas_count", tlas_count)
        ]
    );
    check_layout!(
        &m,
        "PixelOut",
        GpuPixel,
        [("rgb_depth", rgb_depth), ("normal_id", normal_id)]
    );
}

#[test]
fn geometry_stage_structs_match_wgsl_layouts() {
    let m = module(&naivphys::render::geometry::geometry_source("score"));
    check_layout!(
        &m,
        "TargetFrame",
        GpuTargetFrame,
        [
            ("width", width),
            ("height", height),
            ("roi_x", roi_x),
            ("roi_y", roi_y),
            ("roi_width", roi_width),
            ("roi_height", roi_height),
            ("step", step),
            ("image_count", image_count),
            ("first_image", first_image),
            ("moved_count", moved_count),
            ("tolerance", tolerance),
            ("tiles_x", tiles_x)
        ]
    );
    check_layout!(
        &m,
        "HypothesisScore",
        GpuHypothesisScore,
        [
            ("score", score),
            ("agree", agree),
            ("free_space", free_space),
            ("iou", iou)
        ]
    );
    let h = module(&naivphys::render::geometry::geometry_source(
        "render_hypotheses",
    ));
    check_layout!(
        &h,
        "Instance",
        GpuInstance,
        [("world_lo", world_lo), ("flags", flags)]
    );
    let r = module(&naivphys::render::geometry::geometry_source("raster"));
    check_layout!(
        &r,
        "RasterPose",
        GpuRasterPose,
        [
            ("clip_from_object", clip_from_object),
            ("world_from_object_0", world_from_object),
            ("tile", tile),
            ("eye", eye)
        ]
    );
    let f = module(&naivphys::render::geometry::geometry_source("fit_score"));
    check_layout!(
        &f,
        "FitPixel",
        GpuFitPixel,
        [
            ("observed", observed),
            ("background_ll", background_ll),
            ("behind", behind),
            ("colour", colour),
            ("outline", outline),
            ("attention", attention)
        ]
    );
    check_layout!(
        &f,
        "FitConstants",
        GpuFitConstants,
        [
            ("moved_node", moved_node),
            ("depth_only", depth_only),
            ("sigma0", sigma0),
            ("range_hi", range_hi),
            ("outlier", outlier),
            ("llr_clamp", llr_clamp),
            ("pad1", pad1)
        ]
    );
    let e = module(&naivphys::render::geometry::geometry_source("edges"));
    check_layout!(
        &e,
        "EdgeParams",
        GpuEdgeParams,
        [
            ("width", width),
            ("jump", jump),
            ("by_similarity", by_similarity),
            ("high", high),
            ("low", low),
            ("depth_step", depth_step),
            ("cap", cap)
        ]
    );
    assert_eq!(naivphys::render::geometry::TILE, 8);
}
