fn main() {
    println!("dmoc");
}
