use autograd::{Tape, Tensor};
use ftfoot::data::{FrameSource, Source};
use ftfoot::eval::run::traversable_probability;
use ftfoot::eval::Confusion;
use ftfoot::train::checkpointing::load_trained;
use layers::Module;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (model, cfg) = load_trained(std::path::Path::new(&args[1]))?;
    let mut data = cfg.data.clone();
    data.root = args[2].clone().into();
    let split = Source::open(&data, &args[3], false)?;
    for train_mode in [false, true] {
        if train_mode {
            model.train()
        } else {
            model.eval()
        }
        let tape = Tape::<f32>::new();
        let _g = tape.no_grad();
        let mut c = Confusion::default();
        for i in (0..split.len()).step_by(4) {
            let s = split.load_sample(i, false, 0)?;
            let Some(t) = s.freespace.as_ref() else {
                continue;
            };
            let x = Tensor::from_vec(s.rgbd.clone(), &[1, 4, s.height, s.width])?;
            let p = traversable_probability(&model.forward(&tape, &x)?.trav, (t.height, t.width))?;
            let truth: Vec<bool> = t.data.iter().map(|&v| v > 0).collect();
            let pred: Vec<bool> = p.iter().map(|&v| v > 0.5).collect();
            c.add(&truth, &pred);
        }
        println!("train-mode BN {train_mode}: IoU {:.4}", c.scores().iou);
    }
    Ok(())
}
