//! The standard gRPC health service (`grpc.health.v1.Health`): SERVING while
//! the daemon accepts calls, NOT_SERVING once shutdown has begun.

use polycube_api::pb::polycube_service_server::PolycubeServiceServer;
use tonic_health::server::{HealthReporter, health_reporter};

use crate::service::Service;

/// The reporter (to flip the status) and the service to mount.
pub async fn health() -> (
    HealthReporter,
    tonic_health::pb::health_server::HealthServer<impl tonic_health::pb::health_server::Health>,
) {
    let (reporter, server) = health_reporter();
    reporter
        .set_serving::<PolycubeServiceServer<Service>>()
        .await;
    (reporter, server)
}

/// Marks the overall server and the polycube service as not serving.
pub async fn shutting_down(reporter: &HealthReporter) {
    reporter
        .set_not_serving::<PolycubeServiceServer<Service>>()
        .await;
    reporter
        .set_service_status("", tonic_health::ServingStatus::NotServing)
        .await;
}
