//! Prints what the linked libtorch offers (`--info`: only that), then times matrix
//! products (f32 and bf16), a paper-size MLP forward and backward, and Adam, on the CPU.

use std::time::Instant;
use tch::{Device, Kind, Tensor};

fn time<F: FnMut()>(name: &str, n: usize, mut f: F) {
    f();
    let t = Instant::now();
    for _ in 0..n {
        f();
    }
    println!(
        "{name}: {:.3} ms",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}

fn main() {
    tch::set_num_threads(2);
    println!(
        "threads {} mkl {} mkldnn {} openmp {} libtorch_cuda linked {} cuda available {}",
        tch::get_num_threads(),
        tch::utils::has_mkl(),
        tch::utils::has_mkldnn(),
        tch::utils::has_openmp(),
        tch::utils::has_cuda(),
        tch::Cuda::is_available()
    );
    if std::env::args().any(|a| a == "--info") {
        return;
    }
    matrix_products();
    paper_mlp();
}

/// f32 and bf16 products of the paper network's widest layer (batch 256).
fn matrix_products() {
    let opts = (Kind::Float, Device::Cpu);
    let x = Tensor::randn([256, 1024], opts);
    let w = Tensor::randn([512, 1024], opts);
    time("gemm 256x1024x512", 50, || {
        let _ = x.matmul(&w.tr());
    });
    time("linear 256x1024->512", 50, || {
        let _ = x.linear(&w, None::<Tensor>);
    });
    let g = Tensor::randn([256, 512], opts);
    time("grad_in 256x512x1024", 50, || {
        let _ = g.matmul(&w);
    });
    time("grad_w 512x256x1024", 50, || {
        let _ = g.tr().matmul(&x);
    });
    let (xb, wb) = (x.to_kind(Kind::BFloat16), w.to_kind(Kind::BFloat16));
    time("bf16 gemm 256x1024x512", 50, || {
        let _ = xb.matmul(&wb.tr());
    });
    time("bf16 linear", 50, || {
        let _ = xb.linear(&wb, None::<Tensor>);
    });
    time("cast w to bf16", 50, || {
        let _ = w.to_kind(Kind::BFloat16);
    });
    let x512 = Tensor::randn([512, 1024], opts);
    time("gemm 512x1024x512", 50, || {
        let _ = x512.matmul(&w.tr());
    });
}

/// A paper-size MLP's forward, backward and Adam step (batch 256).
fn paper_mlp() {
    let opts = (Kind::Float, Device::Cpu);
    let sizes = [17usize, 1024, 512, 256, 128, 64, 32, 1];
    let ws: Vec<Tensor> = sizes
        .windows(2)
        .map(|s| (Tensor::randn([s[1] as i64, s[0] as i64], opts) * 0.05).set_requires_grad(true))
        .collect();
    let bs: Vec<Tensor> = sizes
        .windows(2)
        .map(|s| Tensor::zeros([s[1] as i64], opts).set_requires_grad(true))
        .collect();
    let inp = Tensor::randn([256, 17], opts);
    let fwd = || {
        let mut h = inp.shallow_clone();
        for (i, (w, b)) in ws.iter().zip(&bs).enumerate() {
            h = h.linear(w, Some(b));
            if i + 1 < ws.len() {
                h = h.relu();
            }
        }
        h
    };
    time("mlp forward no_grad", 20, || {
        tch::no_grad(|| {
            let _ = fwd();
        });
    });
    time("mlp forward", 20, || {
        let _ = fwd();
    });
    let params: Vec<&Tensor> = ws.iter().chain(&bs).collect();
    time("mlp forward+backward", 20, || {
        let y = fwd().mean(Kind::Float);
        let _ = Tensor::run_backward(&[&y], &params, false, false);
    });
    let mut adam = l2e_learner::adam::Adam::new(&params, 3e-4);
    let grads: Vec<Tensor> = params.iter().map(|p| Tensor::randn_like(p)).collect();
    time("adam one mlp", 20, || adam.step(&params, &grads));
}
