//! Certificates for the encrypted link (QUIC with mutual TLS) that the tests
//! and the link bench generate: a CA, and a certificate and key per site in
//! `ca.pem`, `<site>.pem`, `<site>.key`. The bench includes this file too.

/// A CA and one certificate per site, each for `localhost` and 127.0.0.1,
/// usable as server and client (the link is mutually authenticated).
pub fn certificates(dir: &std::path::Path) {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    let ca_key = KeyPair::generate().expect("ca key");
    let mut ca = CertificateParams::new(Vec::<String>::new()).expect("ca params");
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name
        .push(DnType::CommonName, "tactile test CA");
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_cert = ca.self_signed(&ca_key).expect("ca cert");
    std::fs::create_dir_all(dir).expect("certificate dir");
    std::fs::write(dir.join("ca.pem"), ca_cert.pem()).expect("write");
    let issuer = Issuer::from_params(&ca, &ca_key);
    for site in ["robot-site", "operator-site"] {
        let key = KeyPair::generate().expect("key");
        let mut params =
            CertificateParams::new(vec!["localhost".to_owned(), "127.0.0.1".to_owned()])
                .expect("params");
        params.distinguished_name.push(DnType::CommonName, site);
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let cert = params.signed_by(&key, &issuer).expect("sign");
        std::fs::write(dir.join(format!("{site}.pem")), cert.pem()).expect("write");
        std::fs::write(dir.join(format!("{site}.key")), key.serialize_pem()).expect("write");
    }
}
