use nape_runtime::{Options, World};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut model = nape_format::read_file(std::path::Path::new(&a[1])).unwrap();
    let tie_k: f64 = std::env::var("TIE_K")
        .ok()
        .map_or(0.0, |v| v.parse().unwrap());
    let tie_gap: f64 = std::env::var("TIE_GAP")
        .ok()
        .map_or(6e-3, |v| v.parse().unwrap());
    if tie_k > 0.0 {
        let mut ties = 0;
        for i in 0..model.fe_bodies.len() {
            let fb = model.fe_bodies[i].clone();
            let mut elems = Vec::new();
            let mut off = 0;
            for kind in &fb.element_kinds {
                let n = kind.nodes();
                elems.push(&fb.connectivity[off..off + n]);
                off += n;
            }
            let piece = nape_format::connected_pieces(fb.nodes.len(), &elems);
            let mut np_of = vec![usize::MAX; fb.nodes.len()];
            for (e, el) in elems.iter().enumerate() {
                for &n in el.iter() {
                    np_of[n as usize] = piece[e];
                }
            }
            let np = piece.iter().max().map_or(0, |m| m + 1);
            let d = |a: usize, b: usize| {
                (0..3)
                    .map(|c| (fb.nodes[a][c] - fb.nodes[b][c]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            for pa in 0..np {
                for pb in 0..np {
                    if pa == pb {
                        continue;
                    }
                    let na: Vec<usize> = (0..fb.nodes.len()).filter(|&n| np_of[n] == pa).collect();
                    let nb: Vec<usize> = (0..fb.nodes.len()).filter(|&n| np_of[n] == pb).collect();
                    let dist: Vec<f64> = na
                        .iter()
                        .map(|&x| nb.iter().map(|&y| d(x, y)).fold(f64::MAX, f64::min))
                        .collect();
                    let gmin = dist.iter().cloned().fold(f64::MAX, f64::min);
                    if gmin > tie_gap {
                        continue;
                    }
                    for (k, &x) in na.iter().enumerate() {
                        if dist[k] > gmin + 1.5e-3 {
                            continue;
                        }
                        let mut near: Vec<(f64, usize)> =
                            nb.iter().map(|&y| (d(x, y), y)).collect();
                        near.sort_by(|u, v| u.0.partial_cmp(&v.0).unwrap());
                        for &(l, y) in near.iter().take(3) {
                            let a0 = model.anchors.len() as u32;
                            model.anchors.push(nape_format::Anchor::FeNode {
                                fe_body: i as u32,
                                node: x as u32,
                            });
                            model.anchors.push(nape_format::Anchor::FeNode {
                                fe_body: i as u32,
                                node: y as u32,
                            });
                            model.springs.push(
                                nape_format::SpringKind::Crossed,
                                [a0, a0 + 1],
                                tie_k,
                                0.0,
                                l,
                            );
                            ties += 1;
                        }
                    }
                }
            }
        }
        eprintln!("ties: {ties}");
    }
    let sub: usize = a[2].parse().unwrap();
    let na: usize = a.get(3).map_or(0, |s| s.parse().unwrap());
    let nb: usize = a.get(4).map_or(0, |s| s.parse().unwrap());
    let dt = 1.0 / 60.0;
    let mut wa = World::new(
        &model,
        Options {
            newton_iterations: na,
            ..Options::default()
        },
    )
    .unwrap();
    let mut wb = World::new(
        &model,
        Options {
            newton_iterations: nb,
            ..Options::default()
        },
    )
    .unwrap();
    // pieces per FE body: node -> piece
    let mut node_piece = Vec::new();
    let mut piece_info = Vec::new();
    for fb in &model.fe_bodies {
        let mut elems = Vec::new();
        let mut off = 0;
        for kind in &fb.element_kinds {
            let n = kind.nodes();
            elems.push(&fb.connectivity[off..off + n]);
            off += n;
        }
        let piece = nape_format::connected_pieces(fb.nodes.len(), &elems);
        let np = piece.iter().max().map_or(0, |m| m + 1);
        let mut np_of = vec![usize::MAX; fb.nodes.len()];
        let mut info = vec![(0usize, 0.0f64, 0.0f64, 0.0f64); np];
        for (e, el) in elems.iter().enumerate() {
            info[piece[e]].0 += 1;
            for &n in el.iter() {
                np_of[n as usize] = piece[e];
            }
        }
        for (n, &p) in np_of.iter().enumerate() {
            if p != usize::MAX {
                info[p].1 += fb.node_masses[n];
            }
        }
        node_piece.push(np_of);
        piece_info.push(info);
    }
    if std::env::var("GAPS").is_ok() {
        for (i, fb) in model.fe_bodies.iter().enumerate() {
            let np = piece_info[i].len();
            for pa in 0..np {
                for pb in pa + 1..np {
                    let mut best = (f64::MAX, 0usize);
                    let mut close = 0;
                    for (na, &qa) in node_piece[i].iter().enumerate() {
                        if qa != pa {
                            continue;
                        }
                        let mut dmin = f64::MAX;
                        for (nb, &qb) in node_piece[i].iter().enumerate() {
                            if qb != pb {
                                continue;
                            }
                            let d: f64 = (0..3)
                                .map(|c| (fb.nodes[na][c] - fb.nodes[nb][c]).powi(2))
                                .sum::<f64>()
                                .sqrt();
                            dmin = dmin.min(d);
                        }
                        if dmin < best.0 {
                            best = (dmin, na);
                        }
                        if dmin < 3e-3 {
                            close += 1;
                        }
                    }
                    println!(
                        "{} pieces {}-{}: min gap {:.2} mm, nodes of {} within 3 mm: {}",
                        fb.name,
                        pa,
                        pb,
                        best.0 * 1e3,
                        pa,
                        close
                    );
                }
            }
        }
        return;
    }
    eprintln!(
        "system size (kkt, factor): {:?}, dofs {}",
        wa.system_size(),
        wa.dofs()
    );
    let (mut ss, mut sn) = (0.0, 0usize);
    let (mut ka, mut kb) = (Vec::new(), Vec::new());
    let ta = std::time::Instant::now();
    for f in 0..180 {
        wa.skin_positions(&mut ka);
        wb.skin_positions(&mut kb);
        if f > 0 {
            for (p, q) in ka.iter().zip(&kb) {
                ss += (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>();
                sn += 1;
            }
        }
        wa.step(dt).unwrap();
        for _ in 0..sub {
            wb.step(dt / sub as f64).unwrap();
        }
        for i in 0..model.fe_bodies.len() {
            let (xa, xb) = (wa.fe_nodes(i), wb.fe_nodes(i));
            for (n, (p, q)) in xa.iter().zip(xb).enumerate() {
                let pc = node_piece[i][n];
                if pc == usize::MAX {
                    continue;
                }
                let d = (p - q).norm();
                let inf = &mut piece_info[i][pc];
                inf.2 = inf.2.max(d);
                inf.3 += d * d / 180.0;
            }
        }
    }
    // constraint springs per piece: (bodies held to, count)
    let mut held: std::collections::BTreeMap<(usize, usize), Vec<String>> = Default::default();
    for s in 0..model.springs.len() {
        if model.springs.kind[s] != nape_format::SpringKind::Constraint {
            continue;
        }
        let [a, b] = model.springs.anchors[s];
        let (mut fe, mut body) = (None, None);
        for an in [a, b] {
            match &model.anchors[an as usize] {
                nape_format::Anchor::FeNode { fe_body, node } => {
                    fe = Some((*fe_body as usize, *node as usize))
                }
                nape_format::Anchor::Rigid { body: bb, .. } => {
                    body = Some(model.bodies[*bb as usize].name.clone())
                }
                _ => {}
            }
        }
        if let (Some((f, n)), Some(bn)) = (fe, body) {
            held.entry((f, node_piece[f][n])).or_default().push(bn);
        }
    }
    println!(
        "skin RMS A vs B {:.4} mm ({} s)",
        (ss / sn as f64).sqrt() * 1e3,
        ta.elapsed().as_secs_f64()
    );
    for (i, fb) in model.fe_bodies.iter().enumerate() {
        for (p, inf) in piece_info[i].iter().enumerate() {
            let mut h: std::collections::BTreeMap<String, usize> = Default::default();
            for b in held.get(&(i, p)).into_iter().flatten() {
                *h.entry(b.clone()).or_default() += 1;
            }
            println!(
                "{} piece {}: {} elements, {:.2e} kg, max dev {:.2} mm, held {:?}",
                fb.name,
                p,
                inf.0,
                inf.1,
                inf.2 * 1e3,
                h
            );
        }
    }
}
