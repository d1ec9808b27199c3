//! Prints the layout description of every message (the lines `shm/python/softcatch_msgs.py
//! check` compares its mirror against).

fn main() {
    let mut out = String::new();
    softcatch_shm::layout::describe(&mut out).expect("writing to a String cannot fail");
    print!("{out}");
}
