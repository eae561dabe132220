//! Writing render results in the formats robotics tools read: linear float EXR,
//! sRGB PNG, BOP-style 16-bit depth PNG in millimetres, 16-bit instance PNG.
//! Every file is written whole to memory first, then atomically renamed into place.

use super::RenderError;
use super::tracer::SceneImages;
use exr::prelude::*;
use std::io::Cursor;
use std::path::Path;

/// Writes named 32-bit float channels of one image as a losslessly compressed EXR.
pub fn write_exr_channels(
    path: &Path,
    width: u32,
    height: u32,
    channels: Vec<(&str, Vec<f32>)>,
) -> std::result::Result<(), RenderError> {
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|(name, v)| AnyChannel::new(name, FlatSamples::F32(v)))
        .collect();
    let layer = Layer::new(
        (width as usize, height as usize),
        LayerAttributes::named("naivphys"),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list.into_iter().collect()),
    );
    let image = Image::from_layer(layer);
    let mut bytes = Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| RenderError::Image(format!("cannot encode {}: {e}", path.display())))?;
    Ok(crate::io::write(path, bytes.get_ref())?)
}

/// Reads one named float channel of an EXR file.
pub fn read_exr_channel(
    path: &Path,
    name: &str,
) -> std::result::Result<(u32, u32, Vec<f32>), RenderError> {
    let image = read_all_flat_layers_from_file(path)
        .map_err(|e| RenderError::Image(format!("cannot read {}: {e}", path.display())))?;
    let layer = image
        .layer_data
        .first()
        .ok_or_else(|| RenderError::Image(format!("{}: no layer", path.display())))?;
    let size = layer.size;
    let channel = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == name)
        .ok_or_else(|| {
            RenderError::Image(format!("{}: no channel named '{name}'", path.display()))
        })?;
    Ok((
        size.0 as u32,
        size.1 as u32,
        channel.sample_data.values_as_f32().collect(),
    ))
}

/// Linear to sRGB-encoded, both in [0, 1].
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// `img` encoded as PNG.
pub fn png_bytes<P: image::Pixel<Subpixel = S> + image::PixelWithColorType, S: image::Primitive>(
    img: image::ImageBuffer<P, Vec<S>>,
) -> std::result::Result<Vec<u8>, RenderError>
where
    [S]: image::EncodableLayout,
{
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| RenderError::Image(format!("cannot encode a PNG: {e}")))?;
    Ok(out.into_inner())
}

/// Writes the six files of one render into `dir`.
pub fn write_scene_images(dir: &Path, img: &SceneImages) -> std::result::Result<(), RenderError> {
    let (w, h) = (img.width, img.height);
    let plane = |k: usize, v: &[[f32; 3]]| v.iter().map(|p| p[k]).collect::<Vec<f32>>();
    write_exr_channels(
        &dir.join("rgb.exr"),
        w,
        h,
        vec![
            ("R", plane(0, &img.rgb)),
            ("G", plane(1, &img.rgb)),
            ("B", plane(2, &img.rgb)),
        ],
    )?;
    let srgb: Vec<u8> = img
        .rgb
        .iter()
        .flat_map(|p| p.map(|c| (linear_to_srgb(c) * 255.0).round() as u8))
        .collect();
    let save = |name: &str, bytes: Vec<u8>| -> std::result::Result<(), RenderError> {
        Ok(crate::io::write(&dir.join(name), &bytes)?)
    };
    save(
        "rgb.png",
        png_bytes(
            image::RgbImage::from_raw(w, h, srgb)
                .ok_or(RenderError::Input("bad rgb size".into()))?,
        )?,
    )?;
    write_exr_channels(&dir.join("depth.exr"), w, h, vec![("Z", img.depth.clone())])?;
    let depth_mm: Vec<u16> = img
        .depth
        .iter()
        .map(|&z| (z * 1000.0).round().clamp(0.0, 65535.0) as u16)
        .collect();
    save(
        "depth.png",
        png_bytes(
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, depth_mm)
                .ok_or(RenderError::Input("bad depth size".into()))?,
        )?,
    )?;
    let ids: Vec<u16> = img.instance.iter().map(|&i| i.min(65535) as u16).collect();
    save(
        "instance.png",
        png_bytes(
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, ids)
                .ok_or(RenderError::Input("bad instance size".into()))?,
        )?,
    )?;
    write_exr_channels(
        &dir.join("normal.exr"),
        w,
        h,
        vec![
            ("R", plane(0, &img.normal)),
            ("G", plane(1, &img.normal)),
            ("B", plane(2, &img.normal)),
        ],
    )?;
    Ok(())
}

/// Writes the belief view: `belief.png` (grey, 1 - P(object), darker where an object is
/// more likely), `belief_rgb.png` (the weighted mean of the particle views, sRGB) and
/// `belief.exr` (channels P, R, G, B, linear).
pub fn write_belief(
    dir: &Path,
    w: u32,
    h: u32,
    probability: &[f32],
    rgb: &[[f32; 3]],
) -> std::result::Result<(), RenderError> {
    let save = |name: &str, bytes: Vec<u8>| -> std::result::Result<(), RenderError> {
        Ok(crate::io::write(&dir.join(name), &bytes)?)
    };
    let grey: Vec<u8> = probability
        .iter()
        .map(|p| ((1.0 - p.clamp(0.0, 1.0)) * 255.0).round() as u8)
        .collect();
    save(
        "belief.png",
        png_bytes(
            image::GrayImage::from_raw(w, h, grey)
                .ok_or(RenderError::Input("bad belief size".into()))?,
        )?,
    )?;
    let srgb: Vec<u8> = rgb
        .iter()
        .flat_map(|p| p.map(|c| (linear_to_srgb(c) * 255.0).round() as u8))
        .collect();
    save(
        "belief_rgb.png",
        png_bytes(
            image::RgbImage::from_raw(w, h, srgb)
                .ok_or(RenderError::Input("bad belief size".into()))?,
        )?,
    )?;
    let plane = |k: usize| rgb.iter().map(|p| p[k]).collect::<Vec<f32>>();
    write_exr_channels(
        &dir.join("belief.exr"),
        w,
        h,
        vec![
            ("P", probability.to_vec()),
            ("R", plane(0)),
            ("G", plane(1)),
            ("B", plane(2)),
        ],
    )
}
