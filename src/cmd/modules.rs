//! `rover modules`: every slot, its implementations and what each does;
//! the default (the seed's method) is marked.

use crate::exit::Outcome;
use crate::modules::{Slot, implementations};

pub fn run(json: bool) -> Outcome {
    let all = implementations();
    if json {
        let slots: Vec<_> = Slot::ALL
            .iter()
            .map(|&slot| {
                let modules: Vec<_> = all
                    .iter()
                    .filter(|i| i.slot == slot)
                    .map(|i| serde_json::json!({ "name": i.name, "default": i.default, "summary": i.summary }))
                    .collect();
                serde_json::json!({ "slot": slot, "summary": slot.summary(), "modules": modules })
            })
            .collect();
        let out = serde_json::json!({ "slots": slots });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    for slot in Slot::ALL {
        println!("{}: {}", slot.name(), slot.summary());
        for i in all.iter().filter(|i| i.slot == slot) {
            let name = if i.default {
                format!("{} (default)", i.name)
            } else {
                i.name.to_string()
            };
            println!("  {name:<26} {}", i.summary);
        }
    }
    println!(
        "\nChoose in the robot profile, e.g. robots/nexus-2wd.yaml:\n  modules:\n    follower: pure-pursuit"
    );
    Outcome::Ok
}
