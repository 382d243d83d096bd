//! The wheel order, defined once for the whole stack.

/// Number of wheels.
pub const WHEELS: usize = 6;

/// A wheel; its discriminant is its index in every `[_; WHEELS]` array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(usize)]
pub enum Wheel {
    /// Front wheel, on the spring-suspended fork.
    Front = 0,
    /// Left bogie, front wheel.
    LeftFront = 1,
    /// Left bogie, rear wheel.
    LeftRear = 2,
    /// Right bogie, front wheel.
    RightFront = 3,
    /// Right bogie, rear wheel.
    RightRear = 4,
    /// Rear wheel, fixed to the body.
    Rear = 5,
}

impl Wheel {
    /// All wheels in order.
    pub const ALL: [Wheel; WHEELS] = [
        Wheel::Front,
        Wheel::LeftFront,
        Wheel::LeftRear,
        Wheel::RightFront,
        Wheel::RightRear,
        Wheel::Rear,
    ];

    /// Index into per-wheel arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// snake_case name, as used in JSON and on the command line.
    pub const fn name(self) -> &'static str {
        WHEEL_NAMES[self as usize]
    }

    /// Whether the wheel sits on a bogie (bogie wheels carry no lateral force in the model).
    pub const fn is_bogie(self) -> bool {
        !matches!(self, Wheel::Front | Wheel::Rear)
    }

    /// The bogie side (0 left, 1 right) of a bogie wheel.
    pub const fn bogie_side(self) -> Option<usize> {
        match self {
            Wheel::LeftFront | Wheel::LeftRear => Some(0),
            Wheel::RightFront | Wheel::RightRear => Some(1),
            _ => None,
        }
    }
}

/// Wheel names in wheel order.
pub const WHEEL_NAMES: [&str; WHEELS] = [
    "front",
    "left_front",
    "left_rear",
    "right_front",
    "right_rear",
    "rear",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_names_agree() {
        for (i, w) in Wheel::ALL.iter().enumerate() {
            assert_eq!(w.index(), i);
            assert_eq!(w.name(), WHEEL_NAMES[i]);
        }
        assert_eq!(Wheel::ALL.iter().filter(|w| w.is_bogie()).count(), 4);
    }
}
