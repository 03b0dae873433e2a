//! The hoipage bundle (what upstream models write) and result (what hoipage writes), as
//! specified in `docs/bundle.md`: file formats here, geometry in `geom`, the objective in `optim`.

pub mod npy;
