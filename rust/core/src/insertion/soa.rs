//! Structure-of-arrays mirrors of the contact module's scalar types, one value per lane, so that
//! the kernel's loops over lanes vectorise.

use crate::contact::{ContactWrench, CornerContact, CornerFrame, PairGeometry, PegState};
use crate::lanes::Lanes;

/// [`PairGeometry`] of each lane, structure of arrays.
#[derive(Default)]
pub(super) struct GeometryLanes {
    pub(super) peg_half: Lanes,
    pub(super) peg_tip_half: Lanes,
    pub(super) peg_chamfer_height: Lanes,
    pub(super) peg_cot: Lanes,
    pub(super) peg_axis_off: Lanes,
    pub(super) hole_half: Lanes,
    pub(super) mouth_half: Lanes,
    pub(super) hole_chamfer_height: Lanes,
    pub(super) hole_sin: Lanes,
    pub(super) hole_cos: Lanes,
    pub(super) hole_axis_off: Lanes,
    pub(super) friction: Lanes,
}

impl GeometryLanes {
    pub(super) fn set(&mut self, l: usize, g: &PairGeometry) {
        self.peg_half[l] = g.peg_half;
        self.peg_tip_half[l] = g.peg_tip_half;
        self.peg_chamfer_height[l] = g.peg_chamfer_height;
        self.peg_cot[l] = g.peg_cot;
        self.peg_axis_off[l] = g.peg_axis_off;
        self.hole_half[l] = g.hole_half;
        self.mouth_half[l] = g.mouth_half;
        self.hole_chamfer_height[l] = g.hole_chamfer_height;
        self.hole_sin[l] = g.hole_sin;
        self.hole_cos[l] = g.hole_cos;
        self.hole_axis_off[l] = g.hole_axis_off;
        self.friction[l] = g.friction;
    }

    #[inline(always)]
    pub(super) fn get(&self, l: usize) -> PairGeometry {
        PairGeometry {
            peg_half: self.peg_half[l],
            peg_tip_half: self.peg_tip_half[l],
            peg_chamfer_height: self.peg_chamfer_height[l],
            peg_cot: self.peg_cot[l],
            peg_axis_off: self.peg_axis_off[l],
            hole_half: self.hole_half[l],
            mouth_half: self.mouth_half[l],
            hole_chamfer_height: self.hole_chamfer_height[l],
            hole_sin: self.hole_sin[l],
            hole_cos: self.hole_cos[l],
            hole_axis_off: self.hole_axis_off[l],
            friction: self.friction[l],
        }
    }
}

/// Defines a structure of [`Lanes`] arrays mirroring a scalar struct, with `get`/`set` of one lane.
macro_rules! lanes_of {
    ($(#[$m:meta])* $name:ident for $scalar:ident { $($field:ident),* $(,)? }) => {
        $(#[$m])*
        #[derive(Default)]
        pub(super) struct $name { $(pub(super) $field: Lanes),* }
        impl $name {
            #[inline(always)]
            pub(super) fn get(&self, l: usize) -> $scalar {
                $scalar { $($field: self.$field[l]),* }
            }
            #[inline(always)]
            #[allow(dead_code)]
            pub(super) fn set(&mut self, l: usize, v: &$scalar) {
                $(self.$field[l] = v.$field;)*
            }
        }
    };
}

lanes_of! {
    /// [`PegState`] per lane.
    PegLanes for PegState { x, y, psi, depth, vx, vy, wpsi, vdepth }
}
lanes_of! {
    /// [`CornerContact`] per lane.
    ContactLanes for CornerContact { overlap, dir_n, dir_depth, height }
}
lanes_of! {
    /// [`ContactWrench`] per lane.
    WrenchLanes for ContactWrench { fx, fy, fz, mx, my, mz, penetration, normal_max }
}

impl WrenchLanes {
    #[inline(always)]
    pub(super) fn add(&mut self, l: usize, o: &ContactWrench) {
        let mut w = self.get(l);
        w.add(o);
        self.set(l, &w);
    }
}

/// [`CornerFrame`] per lane.
#[derive(Default)]
pub(super) struct FrameLanes {
    pub(super) m: [Lanes; 2],
    pub(super) t: [Lanes; 2],
    pub(super) inv_norm: [Lanes; 2],
}

impl FrameLanes {
    #[inline(always)]
    pub(super) fn set(&mut self, l: usize, f: &CornerFrame) {
        for c in 0..2 {
            (self.m[c][l], self.t[c][l]) = f.corners[c];
            self.inv_norm[c][l] = f.inv_norm[c];
        }
    }
}
