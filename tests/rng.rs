//! The noise streams and resampling draws equal the Python reference's bit for bit.

mod common;

use partdex::rng::{
    resample_indices, stream_seed, NormalStream, TAG_RESAMPLE_OBJECT, TAG_RESAMPLE_PART,
};
use partdex::tensor_file::TensorFile;

fn check(config: &str) {
    let f = TensorFile::open(&common::fixture(&format!("{config}-request.safetensors"))).unwrap();
    let req: serde_json::Value = serde_json::from_str(&f.metadata["request"]).unwrap();
    let seed = req["seed"].as_u64().unwrap();
    let noise = f.f32("noise", None).unwrap();
    let shape = f.entry("noise").unwrap().shape.clone();
    let (n_cand, per) = (shape[0], shape[1] * shape[2]);
    let cands = f.int("candidates", Some(&[n_cand, 2])).unwrap();
    let mut buf = vec![0f32; per];
    for c in 0..n_cand {
        let (n, k) = (cands[2 * c] as u64, cands[2 * c + 1] as u64);
        NormalStream::candidate(seed, n, k).fill(&mut buf);
        let want = &noise[c * per..(c + 1) * per];
        let first_diff = buf.iter().zip(want).position(|(a, b)| a.to_bits() != b.to_bits());
        assert_eq!(first_diff, None, "{config}: candidate ({n},{k}) noise differs");
    }

    let mask = f.int("input.part_mask", None).unwrap();
    let n_points = f.entry("obj.index").unwrap().shape[0];
    let mut scratch = vec![0u32; mask.len()];
    let mut out = vec![0u32; n_points];
    assert!(resample_indices(
        stream_seed(seed, TAG_RESAMPLE_OBJECT, 0, 0),
        mask.len(),
        &mut out,
        &mut scratch
    ));
    let want: Vec<u32> = f.int("obj.index", None).unwrap().iter().map(|&v| v as u32).collect();
    assert_eq!(out, want, "{config}: object resampling");

    let labels = req["part_labels"].as_array().unwrap().len();
    let mut checked = 0;
    for n in 0..labels {
        let name = format!("part.{n}.index");
        if !f.tensors.contains_key(&name) {
            continue;
        }
        let avail: Vec<usize> = (0..mask.len()).filter(|&i| (mask[i] >> n) & 1 == 1).collect();
        assert!(resample_indices(
            stream_seed(seed, TAG_RESAMPLE_PART, n as u64, 0),
            avail.len(),
            &mut out,
            &mut scratch
        ));
        let got: Vec<u32> = out.iter().map(|&i| avail[i as usize] as u32).collect();
        let want: Vec<u32> = f.int(&name, None).unwrap().iter().map(|&v| v as u32).collect();
        assert_eq!(got, want, "{config}: part {n} resampling");
        checked += 1;
    }
    assert!(checked >= 3, "{config}: expected at least 3 resampled parts");
}

#[test]
fn tiny_streams_equal_reference() {
    check("tiny");
}

#[test]
fn paper_streams_equal_reference() {
    check("paper");
}
