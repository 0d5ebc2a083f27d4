//! Inspect a motion file and write it back as BVH.
//!
//! ```text
//! cargo run --example inspect -- SKELETON.asf MOTION.amc [--fps 120] [--out PATH]
//! cargo run --example inspect -- MOTION.bvh [--out PATH]
//! cargo run --example inspect            # a generated walk
//! ```
//! Prints frames, fps, channels, constant channels and gait-cycle lengths, then writes
//! the motion as BVH (default `out/inspect.bvh`).

use std::path::PathBuf;

use idrppo::motion::cycles::{self, ContactParams, Side};
use idrppo::motion::generate::{self, GaitParams};
use idrppo::motion::{amc, asf, bvh, prepare, Motion};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = PathBuf::from("out/inspect.bvh");
    let mut fps = 120.0;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--out" if i + 1 < args.len() => {
                out = PathBuf::from(args.remove(i + 1));
                args.remove(i);
            }
            "--fps" if i + 1 < args.len() => {
                fps = args.remove(i + 1).parse()?;
                args.remove(i);
            }
            _ => i += 1,
        }
    }
    let (label, motion): (String, Motion) = match args.as_slice() {
        [] => ("generated walk".into(), generate::walk(&GaitParams::walk())?),
        [b] if b.to_ascii_lowercase().ends_with(".bvh") => (b.clone(), bvh::read_bvh(b)?),
        [s, m] => {
            let skel = asf::read_asf(s)?;
            (m.clone(), amc::read_amc(m, &skel, fps)?)
        }
        _ => {
            eprintln!(
                "usage: inspect [SKELETON.asf MOTION.amc [--fps F] | MOTION.bvh] [--out PATH]"
            );
            std::process::exit(2);
        }
    };
    println!("motion:   {label}");
    println!("frames:   {}", motion.n_frames());
    println!("fps:      {}", motion.fps());
    println!("channels: {}", motion.n_channels());
    let (_, sel) = prepare::drop_constant_channels(motion.data(), 1e-9)?;
    let constant: Vec<&str> =
        sel.dropped().iter().map(|&c| motion.channel_names()[c].as_str()).collect();
    println!("constant channels ({}): {}", constant.len(), constant.join(" "));
    let keep = cycles::trim_frozen_end(motion.data(), 1e-9)?;
    if keep < motion.n_frames() {
        println!("frozen frames at the end: {}", motion.n_frames() - keep);
    }
    let trimmed = motion.frames(0, keep)?;
    for side in [Side::Left, Side::Right] {
        match cycles::find_contacts(&trimmed, side, &ContactParams::default()) {
            Ok(c) => {
                let lens: Vec<String> =
                    c.windows(2).map(|w| format!("{:.2}", w[1] - w[0])).collect();
                println!(
                    "{side:?} contacts: {} ; cycle lengths (frames): [{}]",
                    c.len(),
                    lens.join(", ")
                );
            }
            Err(e) => println!("{side:?} contacts: not available ({e})"),
        }
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    bvh::write_bvh(&out, &motion)?;
    println!("wrote {}", out.display());
    Ok(())
}
