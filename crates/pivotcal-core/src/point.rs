//! Points tagged with their frame.

use crate::frame::Frame;
use nalgebra::Vector3;
use std::marker::PhantomData;

/// A 3D point expressed in frame `F`, in the input's length unit.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Point<F: Frame> {
    /// The coordinates in frame `F`.
    pub coords: Vector3<f64>,
    frame: PhantomData<F>,
}

impl<F: Frame> Point<F> {
    /// A point from its three coordinates in frame `F`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }

    /// A point from a coordinate vector in frame `F`.
    pub fn from_vector(coords: Vector3<f64>) -> Self {
        Point {
            coords,
            frame: PhantomData,
        }
    }

    /// The origin of frame `F`.
    pub fn origin() -> Self {
        Self::from_vector(Vector3::zeros())
    }

    /// Coordinates as an array, for serialisation.
    pub fn to_array(&self) -> [f64; 3] {
        [self.coords.x, self.coords.y, self.coords.z]
    }

    /// Euclidean distance to another point of the same frame.
    pub fn distance(&self, other: &Self) -> f64 {
        (self.coords - other.coords).norm()
    }
}
