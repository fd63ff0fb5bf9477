//! Nodes, shafts and rotor chains: which degrees of freedom exist and how shafts join them.
//!
//! Nodes are the motor (node 0), the gears (nodes 1..=G) and the plain rotors (after the
//! gears). Shafts join nodes into *rotor chains*, the connected components of the shaft graph (which must be a forest): each chain
//! is one linear finite-element system with its own DOF numbering, node DOFs first (in node
//! order) and shaft-interior DOFs after.

use nalgebra::DMatrix;

use super::check::{count_in, non_negative, positive};
use crate::config::{ModelConfig, ShaftConfig};
use crate::error::ConfigError;
use crate::fe;

/// Name of the motor node in shaft and load references.
pub const MOTOR_NODE: &str = "motor";

/// A rotor chain: the DOFs joined by shafts, with assembled matrices.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Mass matrix \[kg m^2\]: consistent shaft mass plus lumped motor/gear inertias.
    pub mass: DMatrix<f64>,
    /// Stiffness matrix \[N m/rad\].
    pub stiffness: DMatrix<f64>,
    /// Damping matrix \[N m s/rad\] (Rayleigh, per shaft).
    pub damping: DMatrix<f64>,
    /// Gears on this chain (indices into `Model::gears`).
    pub gears: Vec<usize>,
    /// DOF of the motor when the motor is on this chain.
    pub motor_dof: Option<usize>,
    /// DOF the load acts on when it is on this chain.
    pub load_dof: Option<usize>,
    /// Initial angular velocity of every DOF of the chain \[rad/s\].
    pub initial_omega_rad_s: f64,
    /// The shafts assembled into this chain, each with its DOFs end to end.
    pub shafts: Vec<ShaftDofs>,
}

/// Where one shaft's elements sit in its chain: what a modal analysis needs to split the strain
/// energy shaft by shaft.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftDofs {
    /// Index into the configuration's `shafts`.
    pub shaft: usize,
    /// The chain DOFs of the shaft's nodes, from its `from` end to its `to` end.
    pub dofs: Vec<usize>,
    /// Stiffness of each of its elements `G Ip / Le` \[N m/rad\].
    pub element_stiffness_n_m_rad: f64,
}

impl Chain {
    /// Number of angular DOFs.
    pub fn dofs(&self) -> usize {
        self.mass.nrows()
    }

    fn zeros(n: usize) -> Self {
        Chain {
            mass: DMatrix::zeros(n, n),
            stiffness: DMatrix::zeros(n, n),
            damping: DMatrix::zeros(n, n),
            gears: Vec::new(),
            motor_dof: None,
            load_dof: None,
            initial_omega_rad_s: 0.0,
            shafts: Vec::new(),
        }
    }
}

/// The resolved node graph: names, and where each node sits in which chain.
#[derive(Debug, Clone)]
pub struct Topology {
    /// Node names: `motor`, then the gears, then the rotors, in configuration order.
    pub names: Vec<String>,
    /// Number of gears (nodes `1..=gears`).
    pub gears: usize,
    /// Chain of each node.
    pub node_chain: Vec<usize>,
    /// DOF of each node within its chain.
    pub node_dof: Vec<usize>,
    /// The chains, matrices assembled (lumped inertias included).
    pub chains: Vec<Chain>,
}

impl Topology {
    /// Index of node `name`, or an error naming `field` and the nodes that exist.
    pub fn node(&self, field: &str, name: &str) -> Result<usize, ConfigError> {
        self.names.iter().position(|n| n == name).ok_or_else(|| ConfigError::BadReference {
            field: field.to_string(),
            value: name.to_string(),
            reason: format!("no such node; nodes are {}", self.names.join(", ")),
        })
    }

    /// Index into the gears of gear `name` (a node that is neither the motor nor a rotor).
    pub fn gear(&self, field: &str, name: &str) -> Result<usize, ConfigError> {
        match self.node(field, name)? {
            n if n >= 1 && n <= self.gears => Ok(n - 1),
            _ => Err(ConfigError::BadReference {
                field: field.to_string(),
                value: name.into(),
                reason: "must name a gear, not the motor or a rotor".into(),
            }),
        }
    }

    /// Validates the node names and shafts of `cfg` and assembles the chains. Gear names must
    /// already be checked for uniqueness ([`super::gears::check_gears`]).
    pub fn build(cfg: &ModelConfig) -> Result<Self, ConfigError> {
        let mut names = vec![MOTOR_NODE.to_string()];
        names.extend(cfg.gears.iter().map(|g| g.name.clone()));
        for (i, r) in cfg.rotors.iter().enumerate() {
            if r.name.is_empty() || names.contains(&r.name) {
                return Err(ConfigError::BadReference {
                    field: format!("rotors.{i}.name"),
                    value: r.name.clone(),
                    reason: "rotor names must be non-empty, unique (among gears and rotors) and not `motor`".into(),
                });
            }
            positive(&format!("rotors.{i}.inertia_kg_m2"), r.inertia_kg_m2)?;
            names.push(r.name.clone());
        }
        let mut topo = Topology {
            names,
            gears: cfg.gears.len(),
            node_chain: Vec::new(),
            node_dof: Vec::new(),
            chains: Vec::new(),
        };
        let shaft_nodes = topo.shaft_nodes(&cfg.shafts)?;
        topo.number_dofs(&cfg.shafts, &shaft_nodes);
        topo.assemble(&cfg.shafts, &shaft_nodes);
        let (c, d) = (topo.node_chain[0], topo.node_dof[0]);
        topo.chains[c].motor_dof = Some(d);
        topo.chains[c].mass[(d, d)] += cfg.motor.inertia_kg_m2;
        for (i, g) in cfg.gears.iter().enumerate() {
            let (c, d) = (topo.node_chain[i + 1], topo.node_dof[i + 1]);
            topo.chains[c].mass[(d, d)] += g.inertia_kg_m2;
            topo.chains[c].gears.push(i);
        }
        for (i, r) in cfg.rotors.iter().enumerate() {
            let node = 1 + cfg.gears.len() + i;
            let (c, d) = (topo.node_chain[node], topo.node_dof[node]);
            topo.chains[c].mass[(d, d)] += r.inertia_kg_m2;
        }
        Ok(topo)
    }

    /// Checks every shaft and that the shafts form a forest; returns each shaft's end nodes.
    /// Also leaves the union-find's component of each node in `node_chain` (renumbered by
    /// [`Self::number_dofs`]).
    fn shaft_nodes(&mut self, shafts: &[ShaftConfig]) -> Result<Vec<(usize, usize)>, ConfigError> {
        let mut parent: Vec<usize> = (0..self.names.len()).collect();
        let mut ends = Vec::new();
        for (i, s) in shafts.iter().enumerate() {
            let f = |x: &str| format!("shafts.{i}.{x}");
            let a = self.node(&f("from"), &s.from)?;
            let b = self.node(&f("to"), &s.to)?;
            positive(&f("length_m"), s.length_m)?;
            positive(&f("diameter_m"), s.diameter_m)?;
            positive(&f("shear_modulus_pa"), s.shear_modulus_pa)?;
            positive(&f("density_kg_m3"), s.density_kg_m3)?;
            count_in(&f("elements"), s.elements, 1, 1000)?;
            non_negative(&f("rayleigh_alpha"), s.rayleigh_alpha)?;
            non_negative(&f("rayleigh_beta"), s.rayleigh_beta)?;
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            if ra == rb {
                return Err(ConfigError::BadReference {
                    field: f("to"),
                    value: s.to.clone(),
                    reason: format!(
                        "`{}` and `{}` are already joined by shafts: shafts must form a tree (no loops, no shaft from a node to itself)",
                        s.from, s.to
                    ),
                });
            }
            parent[ra] = rb;
            ends.push((a, b));
        }
        self.node_chain = (0..self.names.len()).map(|n| root(&mut parent, n)).collect();
        Ok(ends)
    }

    /// One chain per connected component, in order of first node; node DOFs first.
    fn number_dofs(&mut self, shafts: &[ShaftConfig], ends: &[(usize, usize)]) {
        let n_nodes = self.names.len();
        let mut chain_of_root = vec![usize::MAX; n_nodes];
        let mut dofs: Vec<usize> = Vec::new();
        self.node_dof = vec![0; n_nodes];
        for node in 0..n_nodes {
            let r = self.node_chain[node];
            if chain_of_root[r] == usize::MAX {
                chain_of_root[r] = dofs.len();
                dofs.push(0);
            }
            let c = chain_of_root[r];
            self.node_chain[node] = c;
            self.node_dof[node] = dofs[c];
            dofs[c] += 1;
        }
        for (s, &(a, _)) in shafts.iter().zip(ends) {
            dofs[self.node_chain[a]] += s.elements as usize - 1;
        }
        self.chains = dofs.into_iter().map(Chain::zeros).collect();
    }

    /// Adds every shaft's elements to its chain's matrices.
    fn assemble(&mut self, shafts: &[ShaftConfig], ends: &[(usize, usize)]) {
        let mut next_dof: Vec<usize> = vec![0; self.chains.len()];
        for &c in &self.node_chain {
            next_dof[c] += 1;
        }
        for (si, (s, &(a, b))) in shafts.iter().zip(ends).enumerate() {
            let c = self.node_chain[a];
            let n = s.elements as usize;
            let e = fe::element(
                s.length_m / n as f64,
                s.diameter_m,
                s.shear_modulus_pa,
                s.density_kg_m3,
            );
            let mut dofs = vec![self.node_dof[a]];
            for _ in 1..n {
                dofs.push(next_dof[c]);
                next_dof[c] += 1;
            }
            dofs.push(self.node_dof[b]);
            let ch = &mut self.chains[c];
            let mut asm = fe::ShaftAssembly {
                mass: &mut ch.mass,
                stiffness: &mut ch.stiffness,
                damping: &mut ch.damping,
            };
            for w in dofs.windows(2) {
                asm.add_element(w[0], w[1], &e, s.rayleigh_alpha, s.rayleigh_beta);
            }
            let element_stiffness_n_m_rad = e.stiffness[0][0];
            ch.shafts.push(ShaftDofs { shaft: si, dofs, element_stiffness_n_m_rad });
        }
    }
}

/// Union-find root with path halving.
fn root(p: &mut [usize], mut i: usize) -> usize {
    while p[i] != i {
        p[i] = p[p[i]];
        i = p[i];
    }
    i
}
