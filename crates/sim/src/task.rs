//! The paper's seven tasks and their names.

/// The seven tasks of the paper's data set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Pressing against the wall (normal `y`) while sweeping along it.
    DragMaxStiffnessY,
    /// Quick free-air sweeps in the horizontal plane.
    HorizontalMovementFast,
    /// Slow free-air sweeps in the horizontal plane.
    HorizontalMovementSlow,
    /// Quick descents onto the floor (normal `z`), held briefly.
    TapAndHoldMaxStiffnessZFast,
    /// Slow descents onto the floor, held for seconds.
    TapAndHoldMaxStiffnessZSlow,
    /// Taps alternating between the wall and the floor.
    TappingMaxStiffnessYZ,
    /// Repeated taps on the floor.
    TappingMaxStiffnessZ,
}

impl Task {
    /// All seven, in the paper's order.
    pub const ALL: [Task; 7] = [
        Task::DragMaxStiffnessY,
        Task::HorizontalMovementFast,
        Task::HorizontalMovementSlow,
        Task::TapAndHoldMaxStiffnessZFast,
        Task::TapAndHoldMaxStiffnessZSlow,
        Task::TappingMaxStiffnessYZ,
        Task::TappingMaxStiffnessZ,
    ];

    /// The paper's name, e.g. "Drag Max Stiffness Y".
    pub fn title(self) -> &'static str {
        match self {
            Task::DragMaxStiffnessY => "Drag Max Stiffness Y",
            Task::HorizontalMovementFast => "Horizontal Movement Fast",
            Task::HorizontalMovementSlow => "Horizontal Movement Slow",
            Task::TapAndHoldMaxStiffnessZFast => "Tap and Hold Max Stiffness Z Fast",
            Task::TapAndHoldMaxStiffnessZSlow => "Tap and Hold Max Stiffness Z Slow",
            Task::TappingMaxStiffnessYZ => "Tapping Max Stiffness Y-Z",
            Task::TappingMaxStiffnessZ => "Tapping Max Stiffness Z",
        }
    }

    /// The archive's folder name, e.g. "DragMaxStiffnessY".
    pub fn folder(self) -> &'static str {
        match self {
            Task::DragMaxStiffnessY => "DragMaxStiffnessY",
            Task::HorizontalMovementFast => "HorizontalMovementFast",
            Task::HorizontalMovementSlow => "HorizontalMovementSlow",
            Task::TapAndHoldMaxStiffnessZFast => "TapAndHoldMaxStiffnessZFast",
            Task::TapAndHoldMaxStiffnessZSlow => "TapAndHoldMaxStiffnessZSlow",
            Task::TappingMaxStiffnessYZ => "TappingMaxStiffnessY-Z",
            Task::TappingMaxStiffnessZ => "TappingMaxStiffnessZ",
        }
    }

    /// Looks a task up by its title, folder name or kebab-case name
    /// (case-insensitive, ignoring spaces, `-` and `_`).
    pub fn from_name(name: &str) -> Option<Task> {
        let squash = |s: &str| {
            s.chars()
                .filter(|c| !matches!(c, ' ' | '-' | '_'))
                .flat_map(char::to_lowercase)
                .collect::<String>()
        };
        let wanted = squash(name);
        Task::ALL.into_iter().find(|t| squash(t.folder()) == wanted)
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.title())
    }
}
