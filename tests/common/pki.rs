//! A test PKI made at test time (rcgen): nothing secret is committed. Shared by the security
//! tests and the transport bench.

/// PEM files of a test PKI in `dir`: a CA, and per name a certificate (SAN `localhost`, common
/// name = the name) with its key, signed by the CA. Made at test time: nothing secret committed.
pub fn pki(
    dir: &std::path::Path,
    names: &[&str],
) -> (std::path::PathBuf, Vec<(std::path::PathBuf, std::path::PathBuf)>) {
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair};
    std::fs::create_dir_all(dir).unwrap();
    let ca_key = KeyPair::generate().unwrap();
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name.push(DnType::CommonName, "pathvel test CA");
    let ca_cert = ca.self_signed(&ca_key).unwrap();
    let ca_file = dir.join("ca.pem");
    std::fs::write(&ca_file, ca_cert.pem()).unwrap();
    let issuer = Issuer::new(ca, ca_key);
    let leaves = names
        .iter()
        .map(|name| {
            let key = KeyPair::generate().unwrap();
            let mut p = CertificateParams::new(vec!["localhost".to_string()]).unwrap();
            p.distinguished_name.push(DnType::CommonName, *name);
            let cert = p.signed_by(&key, &issuer).unwrap();
            let (c, k) = (dir.join(format!("{name}.pem")), dir.join(format!("{name}.key")));
            std::fs::write(&c, cert.pem()).unwrap();
            std::fs::write(&k, key.serialize_pem()).unwrap();
            (c, k)
        })
        .collect();
    (ca_file, leaves)
}
